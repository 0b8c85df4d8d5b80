"""Headless throughput of scenario b against the physics floor, measured in the same run.

    python bench/sim.py [--scenario b] [--runs 3] [--operator best-response]

Prints the real-time factor (simulated s per wall s) and the overhead ratio: the world's
wall time over that of a bare pymunk space with the same bodies stepped as many times.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# This file is named like the package it measures: keep bench/ off the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import numpy as np  # noqa: E402

from sim import DecisionRequest, EpisodeEnd, World, bot_operator, scenario_config  # noqa: E402
from sim.physics import build_physics  # noqa: E402


def run_world(scenario: str, seed: int, operator: str) -> tuple[float, float, int, float]:
    world = World(scenario_config(scenario)).reset(seed=seed)
    bot = bot_operator(operator, seed)
    cpu = time.process_time()
    start = time.perf_counter()
    while True:
        event = world.advance()
        if isinstance(event, EpisodeEnd):
            break
        assert isinstance(event, DecisionRequest)
        world.decide(bot.decide(event))
    return time.perf_counter() - start, time.process_time() - cpu, world.steps, world.time


def physics_floor(scenario: str, seed: int, steps: int) -> tuple[float, float]:
    """The same static market and bodies in a bare pymunk space, stepped ``steps`` times."""
    world = World(scenario_config(scenario)).reset(seed=seed)
    cfg = world.config
    physics = build_physics(
        world.market,
        world.market.robot_start,
        0.0,
        (cfg.robot.length, cfg.robot.width),
        world.ped_pos,
        cfg.crowd.radius,
    )
    rng = np.random.default_rng(seed)
    physics.set_velocities(rng.normal(0.0, 0.8, (1 + world.crowd.size, 2)))
    cpu = time.process_time()
    start = time.perf_counter()
    for _ in range(steps):
        physics.step(cfg.dt)
    return time.perf_counter() - start, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="b")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--operator", default="best-response")
    args = parser.parse_args()
    World(scenario_config(args.scenario)).reset(seed=0)  # warm the per-process map caches
    wall = cpu = floor = floor_cpu = sim_time = 0.0
    steps = 0
    for seed in range(args.runs):
        w, c, n, t = run_world(args.scenario, seed, args.operator)
        wall, cpu, steps, sim_time = wall + w, cpu + c, steps + n, sim_time + t
        fw, fc = physics_floor(args.scenario, seed, n)
        floor, floor_cpu = floor + fw, floor_cpu + fc
    crowd = scenario_config(args.scenario).crowd.size
    print(
        f"scenario {args.scenario}: {crowd} pedestrians, {args.runs} crossings, "
        f"{steps} steps, {sim_time:.1f} simulated s"
    )
    print(
        f"world:          {wall:8.3f} s wall  {steps / wall:9.0f} steps/s  "
        f"real-time factor {sim_time / wall:7.1f}x"
    )
    print(
        f"physics floor:  {floor:8.3f} s wall  {steps / floor:9.0f} steps/s  "
        f"real-time factor {sim_time / floor:7.1f}x"
    )
    print(
        f"world, CPU time of this process: {cpu:8.3f} s  real-time factor "
        f"{sim_time / cpu:7.1f}x  (the figure on a shared machine: other load is excluded)"
    )
    print(f"physics floor, CPU time:         {floor_cpu:8.3f} s")
    print(
        f"overhead ratio (world / physics floor): {wall / floor:.2f} wall, "
        f"{cpu / max(floor_cpu, 1e-9):.2f} CPU"
    )


if __name__ == "__main__":
    main()

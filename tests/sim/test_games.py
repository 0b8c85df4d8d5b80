"""Payoffs by look-ahead and the conflict rule on hand-built encounters (DESIGN §2.5)."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import MissionConfig, ZoneConfig
from sim.conflicts import game_tables
from sim.lookahead import Scene, pair_dd_social, price_rollouts
from sim.strategies import nash_p_cooperate, quantal_p_cooperate


def head_on(ped_x: float, ped_vx: float = -1.3, extra: list[tuple[float, float]] | None = None):
    peds = [(ped_x, 0.0), *(extra or [])]
    vel = [(ped_vx, 0.0)] + [(0.0, 0.0)] * len(extra or [])
    return Scene(
        robot_pos=np.zeros(2),
        robot_heading=0.0,
        robot_path=np.array([[0.0, 0.0], [10.0, 0.0]]),
        robot_speed=1.0,
        robot_half_length=0.455,
        robot_half_width=0.25,
        ped_pos=np.array(peds, dtype=float),
        ped_vel=np.array(vel, dtype=float),
        ped_intent=np.array(vel, dtype=float),
        ped_heading=np.full(len(peds), np.pi),
        ped_radius=0.25,
    )


def test_head_on_encounter_is_a_hawk_dove_game():
    costs = price_rollouts(head_on(3.5), [0], ZoneConfig(), tau=1.0, samples=10)
    robot, own, _ = game_tables(
        costs, td=0.0, mission=MissionConfig(urgent=True), pedestrian_weight=1.0
    )
    opp = own[0]
    r = {f"{x}{y}": robot[i, j] for i, x in enumerate("CD") for j, y in enumerate("CD")}
    o = {f"{x}{y}": opp[i, j] for i, x in enumerate("CD") for j, y in enumerate("CD")}
    # DD is the worst outcome for both players ...
    assert r["DD"] == max(r.values()) and o["DD"] == max(o.values())
    # ... and DC (the robot walks on, the pedestrian yields) is the best for the robot.
    assert r["DC"] == min(r.values())
    assert r["DC"] == pytest.approx(0.0)
    # Stopping costs the robot its urgent mission time: 20 (e^(1/20) − 1) = 1.0254.
    assert r["CC"] == pytest.approx(1.0254, abs=1e-3)
    assert o["CC"] == pytest.approx(1.0)  # the pedestrian loses 1 s at w = 1
    # The anti-coordination structure of Hawk–Dove: each prefers to yield against a hawk.
    assert r["CD"] < r["DD"] and o["DC"] < o["DD"]


def test_conflict_starts_when_dd_has_social_cost():
    zones = ZoneConfig()
    near, far = head_on(3.5), head_on(12.0)
    assert pair_dd_social(near, np.array([0]), zones, 1.0, 10)[0] > 0
    assert pair_dd_social(far, np.array([0]), zones, 1.0, 10)[0] == 0
    # Walking away from each other: nothing to resolve.
    apart = head_on(-3.0, ped_vx=-1.3)
    assert pair_dd_social(apart, np.array([0]), zones, 1.0, 10)[0] == 0


def test_three_player_game_prices_every_combination():
    scene = head_on(3.5, extra=[(2.0, 1.0)])
    costs = price_rollouts(scene, [0, 1], ZoneConfig(), tau=1.0, samples=10)
    assert len(costs.combos) == 2 * 2**2
    assert set(costs.combos) == {f"{r}|{a}{b}" for r in "CD" for a in "CD" for b in "CD"}
    _, own, by_combo = game_tables(costs, 0.0, MissionConfig(), 1.0)
    assert len(own) == 2 and len(by_combo) == 8


def test_strategies():
    own = np.array([[1.0, 0.0], [1.0, 8.0]])  # [robot move, own move]: DD is very costly
    assert quantal_p_cooperate(own, 0.0, rationality=2.0) > 0.99  # facing a hawk: yield
    assert quantal_p_cooperate(own, 1.0, rationality=2.0) < 0.5  # facing a dove: walk on
    robot = np.array([[1.0, 3.0], [0.0, 8.0]])
    q = nash_p_cooperate(robot, own, 0.5)
    # The robot is indifferent: q·1 + (1−q)·3 = q·0 + (1−q)·8  ->  q = 5/6
    assert q == pytest.approx(5 / 6)

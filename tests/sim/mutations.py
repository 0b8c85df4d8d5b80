"""Issue 11's rules switched off one at a time, for tests that show each rule is load-bearing.

Where the model has a setting for a rule, the rule is switched off through the config, so
the switch reaches the world's step and the look-ahead's compiled roll-out alike (a
monkeypatched Python function would not reach code that numba has compiled).  Where it
has none, a monkeypatch replaces the Python function that applies it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from sim.config import CrowdConfig, GameConfig, RobotConfig, WorldConfig, ZoneConfig
from sim.features import DecisionRequest, Move


def standing_agents_pay(zones: ZoneConfig) -> ZoneConfig:
    """Rule 1 off: every intruder pays in full, standing or not (an entering share of 1)."""
    return dataclasses.replace(zones, standing_share=1.0)


def blind_to_the_robot(crowd: CrowdConfig) -> CrowdConfig:
    """Rule 2 off: pedestrians do not avoid the robot (no push away from it)."""
    return dataclasses.replace(crowd, robot_avoidance_strength=0.0)


def without_safety_layer(robot: RobotConfig) -> RobotConfig:
    """Rule 3 off: the safety layer never slows the robot (its factor is 1 at any gap).

    ``factor = clip((gap − stop) / (slow − stop), 0, 1)``, and a body's gap ahead is never
    below −(half the robot's length + its radius) > −9 m.
    """
    return dataclasses.replace(robot, safety_slow_gap=-9.0, safety_stop_gap=-10.0)


def pedestrians_c_as_standing_still(crowd: CrowdConfig) -> CrowdConfig:
    """A look-ahead that prices a pedestrian's C as stopping dead (the first build's bug)."""
    return dataclasses.replace(crowd, yield_speed_factor=0.0, step_aside_speed=0.0)


def world(
    config: WorldConfig,
    *,
    zones: Callable[[ZoneConfig], ZoneConfig] | None = None,
    crowd: Callable[[CrowdConfig], CrowdConfig] | None = None,
    robot: Callable[[RobotConfig], RobotConfig] | None = None,
    game: Callable[[GameConfig], GameConfig] | None = None,
    **top: Any,
) -> WorldConfig:
    """``config`` with its sections passed through the given switches and top fields set."""
    return dataclasses.replace(
        config,
        zones=zones(config.zones) if zones else config.zones,
        crowd=crowd(config.crowd) if crowd else config.crowd,
        robot=robot(config.robot) if robot else config.robot,
        game=game(config.game) if game else config.game,
        **top,
    )


def games_from_the_start(game: GameConfig) -> GameConfig:
    """Rule 6 off: the robot's first game may come at t = 0, before it has moved or sensed."""
    return dataclasses.replace(game, first_game_after_s=0.0)


def flip_with_a_carried_generator(self: Any, request: DecisionRequest) -> Move:
    """Rule 8 off: ``Noisy.decide`` drawing from one generator carried from run to run."""
    move: Move = self.inner.decide(request)
    rng = self.__dict__.setdefault("_carried_rng", np.random.default_rng(self.seed))
    if rng.random() < self.p:
        return "D" if move == "C" else "C"
    return move

"""The state of one crossing, and what does not change during it.

``Statics`` holds what a world derives from its config once (map, grids); ``Episode``
holds everything a crossing changes.  The step, the conflict life cycle and the
snapshots are functions of ``(episode, statics)``; none of them imports the world.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config import WorldConfig
from sim.conflicts import Game, MicroConflict
from sim.crowd import Crowd
from sim.features import DecisionRequest, Move
from sim.market import MarketMap
from sim.mission import mission_cost
from sim.physics import Physics
from sim.robot import RobotNavigator
from sim.statics import MarketGrids

Array = NDArray[np.float64]


@dataclass(frozen=True)
class EpisodeEnd:
    """The crossing is over: ``outcome`` is "goal" or "timeout"."""

    outcome: str
    metrics: dict[str, Any]


@dataclass(frozen=True)
class Statics:
    """A world's unchanging parts: its config, map and navigation grids."""

    config: WorldConfig
    market: MarketMap
    grids: MarketGrids


@dataclass
class Episode:
    """Everything one crossing changes; built by ``World.reset``."""

    seed: int
    rng: np.random.Generator
    crowd: Crowd
    physics: Physics
    navigator: RobotNavigator
    robot_heading: float  # rad
    robot_free_length: float  # m, static shortest path from the start to the goal
    state: Array  # (1 + N, 4): x, y, vx, vy of the robot then every pedestrian
    time: float = 0.0  # s since the robot started (after the warm-up)
    steps: int = 0
    started: bool = False  # False during the crowd's warm-up
    crowd_push: Array = field(default_factory=lambda: np.zeros((0, 2)))
    conflict: MicroConflict | None = None
    game: Game | None = None
    robot_move: Move | None = None  # the robot's move in the game being played
    game_ends_at: float = 0.0  # s
    pending: DecisionRequest | None = None
    conflicts: list[MicroConflict] = field(default_factory=list)
    decisions: list[Move] = field(default_factory=list)
    largest_social: float = 0.0  # largest social cost of a finished conflict
    odometer: float = 0.0  # m the robot has driven
    game_started_at: float = 0.0  # s, start of the game being played
    game_odometer: float = 0.0  # m, odometer at its start
    game_social: float = 0.0  # largest social cost charged to the robot in it so far
    played: list[Any] = field(default_factory=list)  # PlayedGame records, in order
    ended: EpisodeEnd | None = None

    @property
    def robot_pos(self) -> Array:
        return self.state[0, :2]

    @property
    def robot_vel(self) -> Array:
        return self.state[0, 2:]

    @property
    def ped_pos(self) -> Array:
        return self.state[1:, :2]

    @property
    def ped_vel(self) -> Array:
        return self.state[1:, 2:]


def time_delay(episode: Episode, statics: Statics) -> float:
    """Time lost against the robot's free-path schedule (s)."""
    left = statics.grids.goal_distance_at(tuple(episode.robot_pos))
    progress = episode.robot_free_length - left
    return max(0.0, episode.time - progress / statics.config.robot.cruise_speed)


def mission_cost_now(episode: Episode, statics: Statics) -> float:
    return mission_cost(time_delay(episode, statics), statics.config.mission)

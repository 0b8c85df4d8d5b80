"""The World: a robot crossing a market, pausing at every game of its micro-conflicts.

``World(config).reset(seed=…)``, then ``advance()`` until it returns a
:class:`DecisionRequest` (call ``decide("C"|"D")``) or an :class:`EpisodeEnd`.
Deterministic for a config, seed and sequence of decisions; one seeded generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim import dynamics, conflict_cycle
from sim.config import WorldConfig
from sim.conflicts import Game, MicroConflict
from sim.crowd import DWELLING, LEAVING, WALKING, Crowd, new_crowd
from sim.features import DecisionRequest, Move
from sim.market import MarketMap, load_map
from sim.mission import mission_cost
from sim.physics import Physics, build_physics
from sim.robot import RobotNavigator
from sim.snapshots import map_geometry, snapshot
from sim.statics import MarketGrids, market_grids

Array = NDArray[np.float64]


@dataclass(frozen=True)
class EpisodeEnd:
    """The crossing is over: ``outcome`` is "goal" or "timeout"."""

    outcome: str
    metrics: dict[str, Any]


class World:
    """One market, one robot, one crowd; built in one step from a frozen config."""

    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        self.market: MarketMap = load_map(config.map_name)
        self.grids: MarketGrids = market_grids(self.market, config)
        self.dt = config.dt
        self._seed: int | None = None

    # -- life cycle -----------------------------------------------------------------

    def reset(self, seed: int) -> World:
        """Start a fresh crossing; everything random is drawn from ``default_rng(seed)``."""
        self._seed = int(seed)
        self.rng = np.random.default_rng(self._seed)
        cfg = self.config
        self.time = 0.0
        self.steps = 0
        self.crowd: Crowd = new_crowd(self.rng, cfg.crowd, len(self.market.shops))
        start = self.market.robot_start
        ped_pos = dynamics.initial_positions(self)
        goal = self.market.robot_goal
        heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
        self.physics: Physics = build_physics(
            self.market,
            start,
            heading,
            (cfg.robot.length, cfg.robot.width),
            ped_pos,
            cfg.crowd.radius,
        )
        self.navigator = RobotNavigator(self.grids.robot, start, goal, cfg.robot)
        self.robot_heading = heading
        self.robot_free_length = self.grids.goal_distance_at(start)
        self.state = self.physics.states()
        self.crowd_push = np.zeros((0, 2))
        self.conflict: MicroConflict | None = None
        self.game: Game | None = None
        self.robot_move: Move | None = None
        self.game_ends_at = 0.0
        self.pending: DecisionRequest | None = None
        self.conflicts: list[MicroConflict] = []
        self.decisions: list[Move] = []
        self.largest_social = 0.0
        self.ended: EpisodeEnd | None = None
        self.navigator.replan(self.robot_pos, self.ped_pos)
        return self

    @property
    def seed(self) -> int:
        if self._seed is None:
            raise RuntimeError("call reset(seed=…) first")
        return self._seed

    @property
    def done(self) -> bool:
        return self.ended is not None

    @property
    def robot_pos(self) -> Array:
        return self.state[0, :2]

    @property
    def ped_pos(self) -> Array:
        return self.state[1:, :2]

    @property
    def ped_vel(self) -> Array:
        return self.state[1:, 2:]

    def time_delay(self) -> float:
        """Time lost against the robot's free-path schedule (s)."""
        progress = self.robot_free_length - self.grids.goal_distance_at(tuple(self.robot_pos))
        return max(0.0, self.time - progress / self.config.robot.cruise_speed)

    def mission_cost(self) -> float:
        return mission_cost(self.time_delay(), self.config.mission)

    # -- the loop -------------------------------------------------------------------

    def advance(self, max_steps: int | None = None) -> DecisionRequest | EpisodeEnd | None:
        """Step until a game needs the robot's move, the episode ends, or max_steps pass."""
        if self.ended is not None:
            return self.ended
        if self.pending is not None:
            return self.pending
        taken = 0
        while max_steps is None or taken < max_steps:
            event = self._step()
            taken += 1
            if event is not None:
                return event
        return None

    def decide(self, move: str) -> None:
        """The robot's move in the pending game; the opponents' drawn moves take effect."""
        if move not in ("C", "D"):
            raise ValueError(f"move must be 'C' or 'D', got {move!r}")
        if self.pending is None:
            raise ValueError("no game is waiting for a decision")
        conflict_cycle.apply_decision(self, move)  # type: ignore[arg-type]
        self.pending = None

    def _step(self) -> DecisionRequest | EpisodeEnd | None:
        event = conflict_cycle.check_games(self)
        if event is not None:
            return event
        end = self._check_end()
        if end is not None:
            return end
        dynamics.step(self)
        return None

    def _check_end(self) -> EpisodeEnd | None:
        goal = np.asarray(self.market.robot_goal)
        reached = float(np.hypot(*(self.robot_pos - goal))) <= self.config.robot.goal_tolerance
        if reached or self.time >= self.config.time_limit_s:
            if self.conflict is not None:
                conflict_cycle.close_conflict(self)
            outcome = "goal" if reached else "timeout"
            self.ended = EpisodeEnd(outcome, self.metrics_for(outcome))
            return self.ended
        return None

    # -- read-outs ------------------------------------------------------------------

    def metrics_for(self, outcome: str = "running") -> dict[str, Any]:
        return {
            "scenario": self.config.scenario,
            "seed": self.seed,
            "outcome": outcome,
            "mission_time_s": round(self.time, 6),
            "time_delay_s": round(self.time_delay(), 6),
            "conflicts": len(self.conflicts),
            "games_per_conflict": [c.games for c in self.conflicts],
            "social_cost": round(sum(c.max_social for c in self.conflicts), 6),
            "contacts": self.physics.robot_contacts,
            "decisions": len(self.decisions),
        }

    def metrics(self) -> dict[str, Any]:
        return self.ended.metrics if self.ended else self.metrics_for()

    def snapshot(self) -> dict[str, Any]:
        """JSON-ready state for drawing (docs/contracts.md)."""
        return snapshot(self)

    def map_geometry(self) -> dict[str, Any]:
        return map_geometry(self.market)


def states_of(world: World) -> dict[str, int]:
    """Counts of pedestrians walking, dwelling and leaving (for tests and displays)."""
    s = world.crowd.state
    return {
        "walking": int((s == WALKING).sum()),
        "dwelling": int((s == DWELLING).sum()),
        "leaving": int((s == LEAVING).sum()),
    }

"""The World: a robot crossing a market, pausing at every game of its micro-conflicts.

``World(config).reset(seed=…)``, then ``advance()`` until it returns a
:class:`DecisionRequest` (call ``decide("C"|"D")``) or an :class:`EpisodeEnd`.
Deterministic for a config, seed and sequence of decisions; one seeded generator.
The state of a crossing is an :class:`~sim.episode.Episode`; the step, the conflict
life cycle and the snapshots are functions of it (none imports this module).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim import conflict_cycle, dynamics
from sim.config import WorldConfig
from sim.crowd import DWELLING, LEAVING, WALKING, Crowd, new_crowd
from sim.episode import Episode, EpisodeEnd, Statics, mission_cost_now, time_delay
from sim.features import DecisionRequest
from sim.market import load_map
from sim.physics import build_physics
from sim.robot import RobotNavigator
from sim.snapshots import frame_view, map_geometry, snapshot
from sim.statics import market_grids

Array = NDArray[np.float64]

__all__ = ["EpisodeEnd", "World", "crowd_states", "states_of"]


class World:
    """One market, one robot, one crowd; built in one step from a frozen config."""

    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        market = load_map(config.map_name)
        self.statics = Statics(config, market, market_grids(market, config))
        self.market = market
        self.grids = self.statics.grids
        self.dt = config.dt
        self._episode: Episode | None = None

    # -- life cycle -----------------------------------------------------------------

    def reset(self, *, seed: int) -> World:
        """Start a fresh crossing; everything random is drawn from ``default_rng(seed)``.

        The crowd first walks (and plays its own games) for ``warmup_s`` with the robot
        held at its start; then the clock is set to 0 and the robot sets off.
        """
        rng = np.random.default_rng(int(seed))
        cfg, market = self.config, self.market
        crowd = new_crowd(rng, cfg.crowd, len(market.shops))
        start, goal = market.robot_start, market.robot_goal
        heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
        physics = build_physics(
            market,
            start,
            heading,
            (cfg.robot.length, cfg.robot.width),
            dynamics.initial_positions(self.statics, rng),
            cfg.crowd.radius,
        )
        episode = Episode(
            seed=int(seed),
            rng=rng,
            crowd=crowd,
            physics=physics,
            navigator=RobotNavigator(self.grids.robot, start, goal, cfg.robot),
            robot_heading=heading,
            robot_free_length=self.grids.goal_distance_at(start),
            state=physics.states(),
        )
        self._episode = episode
        warm_up(episode, self.statics)
        dynamics.replan(episode)
        return self

    @property
    def episode(self) -> Episode:
        if self._episode is None:
            raise RuntimeError("call reset(seed=…) first")
        return self._episode

    @property
    def seed(self) -> int:
        return self.episode.seed

    @property
    def done(self) -> bool:
        return self.episode.ended is not None

    @property
    def time(self) -> float:
        return self.episode.time

    @property
    def steps(self) -> int:
        return self.episode.steps

    @property
    def crowd(self) -> Crowd:
        return self.episode.crowd

    @property
    def pending(self) -> DecisionRequest | None:
        return self.episode.pending

    @property
    def robot_pos(self) -> Array:
        return self.episode.robot_pos

    @property
    def ped_pos(self) -> Array:
        return self.episode.ped_pos

    @property
    def ped_vel(self) -> Array:
        return self.episode.ped_vel

    def time_delay(self) -> float:
        """Time lost against the robot's free-path schedule (s)."""
        return time_delay(self.episode, self.statics)

    def mission_cost(self) -> float:
        return mission_cost_now(self.episode, self.statics)

    # -- the loop -------------------------------------------------------------------

    def advance(self, max_steps: int | None = None) -> DecisionRequest | EpisodeEnd | None:
        """Step until a game needs the robot's move, the episode ends, or max_steps pass."""
        episode = self.episode
        if episode.ended is not None:
            return episode.ended
        if episode.pending is not None:
            return episode.pending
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
        episode = self.episode
        if episode.pending is None:
            raise ValueError("no game is waiting for a decision")
        conflict_cycle.apply_decision(episode, self.statics, move)  # type: ignore[arg-type]
        episode.pending = None

    def _step(self) -> DecisionRequest | EpisodeEnd | None:
        event = conflict_cycle.check_games(self.episode, self.statics)
        if event is not None:
            return event
        end = self._check_end()
        if end is not None:
            return end
        dynamics.step(self.episode, self.statics)
        return None

    def _check_end(self) -> EpisodeEnd | None:
        episode = self.episode
        goal = np.asarray(self.market.robot_goal)
        reached = float(np.hypot(*(episode.robot_pos - goal))) <= self.config.robot.goal_tolerance
        if reached or episode.time >= self.config.time_limit_s:
            if episode.game is not None and episode.robot_move is not None:
                conflict_cycle.finish_game(episode, self.statics)
            conflict_cycle.close_conflict(episode)
            outcome = "goal" if reached else "timeout"
            episode.ended = EpisodeEnd(outcome, self.metrics_for(outcome))
            return episode.ended
        return None

    # -- read-outs ------------------------------------------------------------------

    def metrics_for(self, outcome: str = "running") -> dict[str, Any]:
        episode = self.episode
        played = episode.played
        return {
            "scenario": self.config.scenario,
            "seed": episode.seed,
            "outcome": outcome,
            "mission_time_s": round(episode.time, 6),
            "time_delay_s": round(self.time_delay(), 6),
            "conflicts": len(episode.conflicts),
            "games_per_conflict": [c.games for c in episode.conflicts],
            "social_cost": round(sum(c.max_social for c in episode.conflicts), 6),
            "social_per_conflict": [round(c.max_social, 6) for c in episode.conflicts],
            "contacts": episode.physics.robot_contacts,
            "decisions": len(episode.decisions),
            "robot_d": sum(m == "D" for m in episode.decisions),
            "hawk_dove_games": sum(g.hawk_dove for g in played),
            "flat_c_row_games": sum(g.flat_c_row for g in played),
            "conflicts_with_hawk_dove": len({g.conflict_index for g in played if g.hawk_dove}),
        }

    def metrics(self) -> dict[str, Any]:
        episode = self.episode
        return episode.ended.metrics if episode.ended else self.metrics_for()

    def snapshot(self) -> dict[str, Any]:
        """JSON-ready state for drawing (docs/contracts.md)."""
        return snapshot(self.episode, self.statics)

    def frame_view(self) -> dict[str, Any]:
        """The snapshot's values a live frame needs, agents as one array (sim/snapshots.py)."""
        return frame_view(self.episode, self.statics)

    def map_geometry(self) -> dict[str, Any]:
        return map_geometry(self.market)


def warm_up(episode: Episode, statics: Statics) -> None:
    """The crowd walks and plays for ``warmup_s`` before the robot starts; then the clock is 0."""
    cfg = statics.config
    for _ in range(int(round(cfg.warmup_s / cfg.dt))):
        if episode.steps % dynamics.steps_per(cfg.game.crowd_game_interval, cfg.dt) == 0:
            conflict_cycle.play_crowd_games(episode, statics)
        dynamics.step(episode, statics)
    crowd = episode.crowd
    shift = episode.time
    crowd.dwell_until -= shift
    crowd.yield_until = np.maximum(crowd.yield_until - shift, 0.0)
    episode.time, episode.steps, episode.started = 0.0, 0, True
    episode.physics.robot_contacts = 0


def crowd_states(world: World) -> dict[str, int]:
    """Counts of pedestrians walking, dwelling and leaving (for tests and displays)."""
    s = world.crowd.state
    return {
        "walking": int((s == WALKING).sum()),
        "dwelling": int((s == DWELLING).sum()),
        "leaving": int((s == LEAVING).sum()),
    }


states_of = crowd_states  # the old name, kept for the calibration bench

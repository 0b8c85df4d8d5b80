"""A stored run played back for the browser: frames, and at each game the state, the move
taken and the payoffs the player never saw.

The world is rebuilt from what is stored — scenario, frozen overrides, seed, moves — as
``sim.replay`` does (DESIGN §2.1), stepping the same way, so every game comes back with the
state it had when it was asked.  On the way, a frame is kept every ``frame_every_s`` of
simulated time, for smooth playback between games.  The replayed features are compared
with the stored ones (``max_feature_diff``, 0.0 for an exact replay).
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from sim import DecisionRequest, EpisodeEnd, World, scenario_config
from sim.features import FEATURE_NAMES
from study.models import Decision
from study.plan import _json_safe, get_run

__all__ = ["MAX_FRAMES", "replay_run"]

MAX_FRAMES = 4000  # frames kept at most (a long run at a high rate is thinned out)
MAX_STEPS_AFTER = 200_000  # an unfinished run is played on to its next game at most this far


def _decision_json(decision: Decision) -> dict[str, Any]:
    return {
        "label": decision.label,
        "decided_by": decision.decided_by,
        "operator": decision.operator,
        "reaction_time_ms": decision.reaction_time_ms,
        "sim_time": decision.sim_time,
    }


def _game_json(
    request: DecisionRequest, frame: int, stored: Decision | None, snapshot: dict[str, Any]
) -> dict[str, Any]:
    diff = 0.0
    if stored is not None:
        diff = max(abs(float(getattr(stored, n)) - request.features[n]) for n in FEATURE_NAMES)
    return {
        "decision_index": request.decision_index,
        "conflict_index": request.conflict_index,
        "game_index": request.game_index,
        "sim_time": request.sim_time,
        "frame": frame,
        "opponents": list(request.opponents),
        "urgent": request.urgent,
        "payoffs": {n: float(request.features[n]) for n in FEATURE_NAMES},
        "robot_costs_by_combination": dict(request.robot_costs_by_combination),
        "decision": None if stored is None else _decision_json(stored),
        "feature_diff": diff,
        "snapshot": snapshot,
    }


def replay_run(session: Session, *, run_id: int, frame_every_s: float = 0.25) -> dict[str, Any]:
    """The whole playback of run ``run_id`` (see the module docstring).

    ``frame_every_s`` 0 keeps only the frames at the games and the last one.
    Raises :class:`NotFound` for an unknown run.
    """
    run = get_run(session, run_id=run_id)
    stored = list(
        session.scalars(
            select(Decision).where(Decision.run_id == run_id).order_by(Decision.decision_index)
        )
    )
    config = scenario_config(run.scenario, **(run.config_overrides or {}))
    world = World(config).reset(seed=run.seed)
    if frame_every_s > 0:  # never more frames than MAX_FRAMES over the whole time limit
        frame_every_s = max(frame_every_s, float(config.time_limit_s) / MAX_FRAMES)
    step_chunk = max(1, round(frame_every_s / world.dt)) if frame_every_s > 0 else None
    frames: list[dict[str, Any]] = [world.snapshot()]
    games: list[dict[str, Any]] = []
    end: EpisodeEnd | None = None
    stepped_after = 0
    while True:
        event = world.advance(max_steps=step_chunk)
        if event is None:
            frames.append(world.snapshot())
            if len(games) >= len(stored):
                stepped_after += step_chunk or 0
                if stepped_after > MAX_STEPS_AFTER:
                    break
            continue
        if isinstance(event, EpisodeEnd):
            end = event
            frames.append(world.snapshot())
            break
        index = event.decision_index
        mine = stored[index] if index < len(stored) else None
        snapshot = world.snapshot()
        frames.append(snapshot)
        games.append(_game_json(event, len(frames) - 1, mine, snapshot))
        if mine is None:  # the run stopped here: this game was never answered
            break
        world.decide(mine.label)
    thinned, mapping = _thin(frames, MAX_FRAMES, {g["frame"] for g in games})
    for game in games:
        game["frame"] = mapping[game["frame"]]
    diffs = [g["feature_diff"] for g in games if g["decision"] is not None]
    return {
        "run": {
            "id": run.id,
            "participant_id": run.participant_id,
            "study_id": run.study_id,
            "position": run.position,
            "scenario": run.scenario,
            "seed": run.seed,
            "practice": run.is_practice,
            "status": run.status,
            "outcome": run.outcome,
            "config_overrides": run.config_overrides or {},
        },
        "dt": world.dt,
        "map": world.map_geometry(),
        "frames": thinned,
        "games": games,
        "stored_decisions": len(stored),
        "replayed_decisions": sum(g["decision"] is not None for g in games),
        "max_feature_diff": max(diffs) if diffs else 0.0,
        "end": None
        if end is None
        else {"outcome": end.outcome, "metrics": _json_safe(world.metrics())},
    }


def _thin(
    frames: list[dict[str, Any]], limit: int, keep: set[int]
) -> tuple[list[dict[str, Any]], dict[int, int]]:
    """At most about ``limit`` frames, always keeping those in ``keep`` and the last one."""
    stride = max(1, math.ceil(len(frames) / limit))
    chosen = [i for i in range(len(frames)) if i % stride == 0 or i in keep or i == len(frames) - 1]
    return [frames[i] for i in chosen], {old: new for new, old in enumerate(chosen)}

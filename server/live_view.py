"""A read-only view of the live runs for the monitor: who is connected, which game waits.

``server.live_runs.LiveRunRegistry`` keeps its handles private; this module only reads
them (never opens, steps or evicts a run) and classifies each participant's session. Runs
driven by another process (``--workers N``, other hosts) are seen through their leases.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from server.live_runs import LiveRunRegistry
from study.models import utcnow
from study.monitor import ParticipantProgress

IDLE_AFTER_S = 60.0  # a connected session with a game waiting this long is idle
AWAY_AFTER = timedelta(minutes=5)  # not seen for this long between runs: away


@dataclass(frozen=True)
class LiveState:
    """What the registry knows of one run."""

    attached: bool  # a connection drives it now
    pending_index: int | None  # the decision index of the game waiting, if any
    sim_time: float | None
    idle_s: float  # seconds since the handle was last taken or released


def live_states(
    registry: LiveRunRegistry | None, run_ids: list[int] | None = None
) -> dict[int, LiveState]:
    """Run id -> its live state: the runs this process holds in memory, and those of
    ``run_ids`` that another process drives now (its lease's last heartbeat)."""
    if registry is None:
        return {}
    handles = dict(getattr(registry, "_handles", {}))  # read-only peek at the registry
    now = time.monotonic()
    states = {}
    wall = utcnow()
    others = [run_id for run_id in run_ids or [] if run_id not in handles]
    for run_id, lease in registry.lease_states(others).items():
        if lease.live(wall):
            states[run_id] = LiveState(
                attached=True,
                pending_index=lease.pending_index,
                sim_time=lease.sim_time,
                idle_s=0.0,
            )
    for run_id, handle in handles.items():
        pending = handle.live.pending
        world = handle.live.world
        states[run_id] = LiveState(
            attached=handle.attached,
            pending_index=None if pending is None else pending.decision_index,
            sim_time=float(getattr(world, "time", 0.0)) if world is not None else None,
            idle_s=now - handle.last_used,
        )
    return states


def _state_of(
    person: ParticipantProgress, live: LiveState | None, now: datetime
) -> tuple[str, float | None]:
    """(session state, seconds waiting) for one participant."""
    if person.completion_code is not None:
        return "completed", None
    if person.consented_at is None:
        return "not started", None
    current = person.current_run
    if live is not None and live.attached:
        if live.pending_index is not None:
            since = person.last_decision_at or (current.started_at if current else None)
            waited = (now - since).total_seconds() if since else None
            if waited is not None and waited > IDLE_AFTER_S:
                return "idle", waited
            return "deciding", waited
        return "playing", None
    if current is not None and current.status == "running":
        return "dropped", None
    seen = person.last_seen_at
    if seen is not None and now - seen > AWAY_AFTER:
        return "away", None
    return "between runs", None


def monitor_rows(
    people: list[ParticipantProgress], registry: LiveRunRegistry | None
) -> list[dict[str, Any]]:
    """The monitor's rows: each participant's progress, live state and current game."""
    run_ids = [p.current_run.id for p in people if p.current_run is not None]
    states = live_states(registry, run_ids)
    now = utcnow()
    rows = []
    for person in people:
        current = person.current_run
        live = states.get(current.id) if current is not None else None
        state, waited = _state_of(person, live, now)
        row = person.to_json()
        row["state"] = state
        row["waiting_s"] = waited
        row["connected"] = bool(live and live.attached)
        row["current_game"] = None if live is None else live.pending_index
        row["sim_time"] = None if live is None else live.sim_time
        rows.append(row)
    return rows

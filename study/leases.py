"""Run leases: exactly one server process drives a live run at a time.

A process that is about to drive a run (a participant's WebSocket reached it) takes the
run's lease: ``acquire_lease`` always succeeds, because the participant's newest connection
is the one that counts (a reload, a reconnect through a load balancer, a second tab). It
bumps the lease's ``generation``, the fencing token::

    run_leases(run_id, holder, generation, heartbeat_at, ...)
      acquire  : holder := me, generation += 1        (a new row starts at 1)
      heartbeat: heartbeat_at := now   WHERE holder = me AND generation = mine
      fence    : the same, inside the transaction that stores a decision or ends the run
      release  : holder := NULL        WHERE holder = me AND generation = mine

Every write a driver makes for the run (a decision, the run's end) first runs the fence
in the same transaction. The fence is an UPDATE of the lease row, so it waits for a
concurrent take-over (row lock on PostgreSQL, the write lock on SQLite) and fails once
another process holds the lease: :class:`~study.errors.LeaseLost`, nothing stored. The
previous holder learns of the take-over at its next heartbeat (about a second) and stops.
Two processes therefore never both store anything for a run, and the new holder rebuilds
the world by deterministic replay from what was stored before it took over.

``generation`` also tells a process whether its world in memory is still current: if the
generation it takes is the one after its own, nobody else drove the run in between.
"""

from __future__ import annotations

import os
import secrets
import socket
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy import Update, case, select, tuple_, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from study.errors import LeaseLost
from study.models import RunLease, utcnow

STALE_AFTER = timedelta(seconds=5)  # a holder silent this long is gone (monitor, tests)


def process_holder() -> str:
    """A name for this process that no other process (on any host) shares."""
    return f"{socket.gethostname()}:{os.getpid()}:{secrets.token_hex(4)}"


@dataclass(frozen=True)
class Lease:
    """What a driver holds: the run, its own name and the generation it took."""

    run_id: int
    holder: str
    generation: int

    def fence(self, session: Session) -> None:
        """Inside a write transaction: raise :class:`LeaseLost` unless this lease still
        holds (and refresh its heartbeat). Nothing is committed here."""
        if not _touch(session, self, {}):
            session.rollback()
            raise LeaseLost(f"run {self.run_id} is driven by another process now")


@dataclass(frozen=True)
class LeaseState:
    """A lease as the monitor sees it."""

    holder: str | None
    heartbeat_at: datetime
    sim_time: float | None
    pending_index: int | None

    def live(self, now: datetime) -> bool:
        return self.holder is not None and now - self.heartbeat_at < STALE_AFTER


def acquire_lease(session: Session, *, run_id: int, holder: str) -> Lease:
    """Take run ``run_id``'s lease for ``holder`` (always succeeds) and commit."""
    for _ in range(3):  # an insert can lose a race with another process's insert
        now = utcnow()
        taken = session.execute(
            update(RunLease)
            .where(RunLease.run_id == run_id)
            .values(
                holder=holder,
                generation=RunLease.generation + 1,
                acquired_at=now,
                heartbeat_at=now,
            )
        )
        if taken.rowcount == 0:  # type: ignore[attr-defined]
            session.add(RunLease(run_id=run_id, holder=holder, generation=1, acquired_at=now))
        try:
            session.commit()
        except IntegrityError:
            session.rollback()
            continue
        generation = session.scalar(
            select(RunLease.generation).where(RunLease.run_id == run_id, RunLease.holder == holder)
        )
        session.commit()
        if generation is not None:
            return Lease(run_id=run_id, holder=holder, generation=int(generation))
    raise LeaseLost(f"could not take the lease of run {run_id}")


def heartbeat(
    session: Session,
    *,
    leases: Mapping[Lease, tuple[float | None, int | None]],
) -> set[Lease]:
    """Refresh ``leases`` (lease -> (sim_time, pending_index)) and commit; the lost ones.

    One UPDATE for all of them (a process drives dozens of runs; one statement per run
    cost as much as drawing them), then one SELECT of those still held.
    """
    if not leases:
        return set()
    held = tuple_(RunLease.run_id, RunLease.holder, RunLease.generation).in_(
        [(lease.run_id, lease.holder, lease.generation) for lease in leases]
    )
    times = {lease.run_id: progress[0] for lease, progress in leases.items()}
    pending = {lease.run_id: progress[1] for lease, progress in leases.items()}
    session.execute(
        update(RunLease)
        .where(held)
        .values(
            heartbeat_at=utcnow(),
            sim_time=case(times, value=RunLease.run_id, else_=RunLease.sim_time),
            pending_index=case(pending, value=RunLease.run_id, else_=RunLease.pending_index),
        )
        .execution_options(synchronize_session=False)
    )
    rows = session.execute(
        select(RunLease.run_id, RunLease.holder, RunLease.generation).where(held)
    )
    kept = {Lease(run_id=r, holder=str(h), generation=int(g)) for r, h, g in rows}
    session.commit()
    return set(leases) - kept


def release_lease(session: Session, *, lease: Lease) -> None:
    """Give the lease up (the connection ended); nothing happens if it was lost already."""
    session.execute(_holding(lease).values(holder=None, heartbeat_at=utcnow()))
    session.commit()


def lease_states(session: Session, *, run_ids: list[int]) -> dict[int, LeaseState]:
    """The leases of ``run_ids`` that exist (run id -> state)."""
    if not run_ids:
        return {}
    rows = session.scalars(select(RunLease).where(RunLease.run_id.in_(run_ids)))
    return {
        row.run_id: LeaseState(row.holder, row.heartbeat_at, row.sim_time, row.pending_index)
        for row in rows
    }


def _holding(lease: Lease) -> Update:
    return update(RunLease).where(
        RunLease.run_id == lease.run_id,
        RunLease.holder == lease.holder,
        RunLease.generation == lease.generation,
    )


def _touch(session: Session, lease: Lease, values: dict[str, float | int | None]) -> bool:
    result = session.execute(_holding(lease).values(heartbeat_at=utcnow(), **values))
    return bool(result.rowcount)  # type: ignore[attr-defined]

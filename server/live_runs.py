"""Runs being played right now, kept in memory and keyed by run id.

A reloaded page or a dropped connection finds its run here, exactly where it was. A run
that is not here (the server restarted, or it was evicted when idle) is rebuilt by
``LiveRun.open``, which replays its stored seed and decisions.

Several processes (``giveway serve --workers N``, or several hosts) share the database:
a process drives a run only while it holds the run's lease (study/leases.py). Attaching
a connection takes the lease; the world kept in memory is reused only if nobody else
drove the run since (the lease's generation is the next one), else it is replayed. A
heartbeat task refreshes this process's leases every second; a lease another process
took is *lost*: its connection is told to stop (4409) and its world is dropped.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import anyio
import anyio.to_thread
from sqlalchemy.orm import Session

from server.stepper import Stepper
from sim.features import DecisionRequest
from study.leases import (
    Lease,
    LeaseState,
    acquire_lease,
    heartbeat,
    lease_states,
    process_holder,
    release_lease,
)

if TYPE_CHECKING:
    from study.runs import LiveRun

log = logging.getLogger(__name__)

IDLE_EVICT_S = 30 * 60.0  # an unattached run is dropped from memory after this long
HEARTBEAT_S = 1.0  # how often this process refreshes its leases (and learns of losses)


def snapshot_hash(snapshot: dict[str, Any]) -> str:
    """A short digest of a snapshot, equal for equal states (e.g. before and after replay)."""
    canonical = json.dumps(snapshot, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


@dataclass(eq=False)
class RunHandle:
    """One live run: its ``LiveRun`` and who is driving it.

    Only one connection drives a run at a time (:meth:`take_over`); a pymunk space is not
    thread-safe, so every call into the world goes through :meth:`call`, one at a time.
    """

    run_id: int
    live: LiveRun
    decided_by: str
    announced: DecisionRequest | None = None  # the pending game the client was told about
    map_message: str = ""
    last_used: float = field(default_factory=time.monotonic)
    _world_lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    _drive_lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    _driver_stop: asyncio.Event | None = None

    async def call(
        self,
        fn: Callable[..., Any],
        *args: Any,
        stepper: Stepper | None = None,
        **kwargs: Any,
    ) -> Any:
        """Runs ``fn`` in a worker thread, never two at once for this run: in one of the
        ``stepper``'s threads (server/stepper.py), else in anyio's shared pool."""
        async with self._world_lock:
            if stepper is not None:
                return await stepper.run(fn, *args, **kwargs)
            return await anyio.to_thread.run_sync(lambda: fn(*args, **kwargs))

    async def take_over(self) -> asyncio.Event:
        """Makes the caller the run's only driver; the previous one is told to stop.

        Returns the event that is set when a later connection takes over in turn.
        """
        if self._driver_stop is not None:
            self._driver_stop.set()
        await self._drive_lock.acquire()
        stop = asyncio.Event()
        self._driver_stop = stop
        self.last_used = time.monotonic()
        return stop

    def release(self, stop: asyncio.Event) -> None:
        if self._driver_stop is stop:
            self._driver_stop = None
        self.last_used = time.monotonic()
        self._drive_lock.release()

    def stop_driver(self) -> None:
        """Tells the connection driving this run to stop (the lease was lost)."""
        if self._driver_stop is not None:
            self._driver_stop.set()

    @property
    def attached(self) -> bool:
        return self._drive_lock.locked()


class LiveRunRegistry:
    """The in-memory registry of this process's live runs (one per app), with their leases."""

    def __init__(
        self,
        open_run: Callable[[int], LiveRun],
        simulation_threads: int = 1,
        session_factory: Callable[[], Session] | None = None,
    ) -> None:
        self._open_run = open_run  # run id -> LiveRun (may replay; called in a thread)
        self._sessions = session_factory  # None: no leases (one process, e.g. unit tests)
        self.holder = process_holder()
        self._handles: dict[int, RunHandle] = {}
        self._opening: dict[int, asyncio.Lock] = {}
        self.stepper = Stepper(simulation_threads)  # the threads stepping worlds
        self._opener: anyio.CapacityLimiter | None = None
        self._heartbeat: asyncio.Task[None] | None = None

    @property
    def opening_limiter(self) -> anyio.CapacityLimiter:
        """One run is opened (built, warmed up or replayed: up to seconds of CPU) at a time.
        In anyio's shared pool, a crowd of participants starting together took every
        thread, and plain HTTP requests (consent, state) timed out behind them."""
        if self._opener is None:
            self._opener = anyio.CapacityLimiter(1)
        return self._opener

    def __len__(self) -> int:
        return len(self._handles)

    async def handle(self, run_id: int, decided_by: str) -> RunHandle:
        """The run's handle for a connection about to drive it: takes the run's lease,
        reuses the world in memory if nobody drove the run meanwhile, else replays it."""
        lock = self._opening.setdefault(run_id, asyncio.Lock())
        async with lock:
            lease = await self._acquire(run_id)
            found = self._handles.get(run_id)
            if found is not None and not _continues(found.live.lease, lease):
                found.stop_driver()  # driven elsewhere meanwhile: this world is stale
                del self._handles[run_id]
                found = None
            if found is None:
                live = await anyio.to_thread.run_sync(
                    self._open_run, run_id, limiter=self.opening_limiter
                )
                found = RunHandle(run_id=run_id, live=live, decided_by=decided_by)
                self._handles[run_id] = found
            found.live.lease = lease
        self._opening.pop(run_id, None)
        self._evict_idle()
        self._start_heartbeat()
        return found

    async def release(self, handle: RunHandle, stop: asyncio.Event, lease: Lease | None) -> None:
        """The connection with ``stop``, which took ``lease``, ended: give that lease up.
        If another connection of this process took the run since, its newer lease stays
        (the release only matches the generation it names)."""
        handle.release(stop)
        if handle.attached or lease is None or self._sessions is None:
            return
        with contextlib.suppress(Exception):  # the database is away: the lease goes stale
            await anyio.to_thread.run_sync(self._write, release_lease, {"lease": lease})

    def lease_states(self, run_ids: list[int]) -> dict[int, LeaseState]:
        """The database's leases of ``run_ids`` (any process's); blocking, for a thread."""
        if self._sessions is None:
            return {}
        states: dict[int, LeaseState] = self._write(lease_states, {"run_ids": run_ids})
        return states

    def discard(self, run_id: int) -> None:
        """Forgets a run (it ended); a later ``handle`` would replay it from the database."""
        self._handles.pop(run_id, None)

    async def _acquire(self, run_id: int) -> Lease | None:
        if self._sessions is None:
            return None
        arguments = {"run_id": run_id, "holder": self.holder}
        lease: Lease = await anyio.to_thread.run_sync(self._write, acquire_lease, arguments)
        return lease

    def _write(self, action: Callable[..., Any], arguments: dict[str, Any]) -> Any:
        assert self._sessions is not None
        with self._sessions() as session:
            return action(session, **arguments)

    def _start_heartbeat(self) -> None:
        if self._sessions is not None and (self._heartbeat is None or self._heartbeat.done()):
            self._heartbeat = asyncio.get_running_loop().create_task(self._beat())

    async def _beat(self) -> None:
        """Every HEARTBEAT_S: refresh the leases of attached runs; stop the lost ones."""
        while True:
            await asyncio.sleep(HEARTBEAT_S)
            driven = {
                handle.live.lease: (handle, _progress(handle))
                for handle in list(self._handles.values())
                if handle.attached and handle.live.lease is not None
            }
            if not driven:
                continue
            leases = {lease: progress for lease, (_, progress) in driven.items()}
            try:
                lost = await anyio.to_thread.run_sync(self._write, heartbeat, {"leases": leases})
            except Exception:  # the database is away for a moment: try again next beat
                log.warning("lease heartbeat failed", exc_info=True)
                continue
            for lease in lost:
                handle = driven[lease][0]
                if not handle.attached or handle.live.lease != lease:
                    continue  # released meanwhile, or taken again by this process
                log.info("run %s was taken over by another process", lease.run_id)
                handle.stop_driver()
                if self._handles.get(lease.run_id) is handle:
                    del self._handles[lease.run_id]

    def _evict_idle(self) -> None:
        now = time.monotonic()
        for run_id, handle in list(self._handles.items()):
            if not handle.attached and now - handle.last_used > IDLE_EVICT_S:
                del self._handles[run_id]


def _continues(held: Lease | None, taken: Lease | None) -> bool:
    """True if ``taken`` directly follows ``held``: nobody drove the run in between."""
    if taken is None:
        return True  # no leases at all (a single process)
    return held is not None and held.generation + 1 == taken.generation


def _progress(handle: RunHandle) -> tuple[float | None, int | None]:
    """(sim time, pending decision index) of a run, for the monitor (read without the lock)."""
    pending = handle.live.pending
    world = handle.live.world
    sim_time = float(getattr(world, "time", 0.0)) if world is not None else None
    return sim_time, None if pending is None else pending.decision_index

"""Runs being played right now, kept in memory and keyed by run id.

A reloaded page or a dropped connection finds its run here, exactly where it was. A run
that is not here (the server restarted, or it was evicted when idle) is rebuilt by
``LiveRun.open``, which replays its stored seed and decisions.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import anyio
import anyio.to_thread

from sim.features import DecisionRequest

if TYPE_CHECKING:
    from study.runs import LiveRun

IDLE_EVICT_S = 30 * 60.0  # an unattached run is dropped from memory after this long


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
        limiter: anyio.CapacityLimiter | None = None,
        **kwargs: Any,
    ) -> Any:
        """Runs ``fn`` in a worker thread, never two at once for this run.

        ``limiter`` bounds how many such calls run at once across all runs (the default:
        anyio's shared pool).
        """
        async with self._world_lock:
            return await anyio.to_thread.run_sync(lambda: fn(*args, **kwargs), limiter=limiter)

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

    @property
    def attached(self) -> bool:
        return self._drive_lock.locked()


class LiveRunRegistry:
    """The in-memory registry of live runs (one per app)."""

    def __init__(self, open_run: Callable[[int], LiveRun], simulation_threads: int = 2) -> None:
        self._open_run = open_run  # run id -> LiveRun (may replay; called in a thread)
        self._handles: dict[int, RunHandle] = {}
        self._opening: dict[int, asyncio.Lock] = {}
        self._simulation_threads = simulation_threads
        self._limiter: anyio.CapacityLimiter | None = None

    @property
    def simulation_limiter(self) -> anyio.CapacityLimiter:
        """Bounds the threads stepping worlds at once. Stepping holds the GIL, so more
        threads than cores only add contention, and commits (which must be quick, the
        participant waits for the ack) would queue behind them in a shared pool."""
        if self._limiter is None:  # made lazily: a limiter belongs to the running loop
            self._limiter = anyio.CapacityLimiter(self._simulation_threads)
        return self._limiter

    def __len__(self) -> int:
        return len(self._handles)

    async def handle(self, run_id: int, decided_by: str) -> RunHandle:
        """The run's handle, opening (and replaying) it on first use."""
        found = self._handles.get(run_id)
        if found is not None:
            return found
        lock = self._opening.setdefault(run_id, asyncio.Lock())
        async with lock:
            found = self._handles.get(run_id)
            if found is None:
                live = await anyio.to_thread.run_sync(self._open_run, run_id)
                found = RunHandle(run_id=run_id, live=live, decided_by=decided_by)
                self._handles[run_id] = found
        self._opening.pop(run_id, None)
        self._evict_idle()
        return found

    def discard(self, run_id: int) -> None:
        """Forgets a run (it ended); a later ``handle`` would replay it from the database."""
        self._handles.pop(run_id, None)

    def _evict_idle(self) -> None:
        now = time.monotonic()
        for run_id, handle in list(self._handles.items()):
            if not handle.attached and now - handle.last_used > IDLE_EVICT_S:
                del self._handles[run_id]

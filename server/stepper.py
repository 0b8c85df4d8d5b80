"""The threads that step this process's worlds, fed in batches without a turn of the loop.

Every live session advances its world 20 times a second off the event loop. Through
anyio's ``to_thread.run_sync`` with a one-token limiter, each hand-over took a turn of the
loop: the thread finished a world, the loop woke, released the token, woke the next
session, which queued its world; meanwhile the thread sat idle. With 25 sessions per
process the thread was idle most of each tick and the frames fell behind (50 sessions at
20 Hz on 2 cores: 15 Hz with the machine a third idle).

Here the calls made in one turn of the loop go to the thread as one batch, and their
results come back as one: the sessions' tickers wake on a shared clock
(``aligned_tick``), so a process's 25 frames of a tick cost one hand-over each way, not
25. A batch runs its calls one after the other; one that raises fails only its caller.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import anyio

T = TypeVar("T")
Call = tuple[Callable[[], Any], "asyncio.Future[Any]"]


def aligned_tick(now: float, interval: float) -> float:
    """The next tick of a clock of period ``interval`` shared by every session at that
    rate (monotonic time), so that their steps are batched together."""
    return (math.floor(now / interval) + 1) * interval


class Stepper:
    """``threads`` worker threads for stepping worlds (stepping holds the GIL: one is best)."""

    def __init__(self, threads: int = 1) -> None:
        self.threads = threads
        self._pool: ThreadPoolExecutor | None = None
        self._batch: list[Call] = []
        self.batches = 0  # batches handed over so far, and the calls in them
        self.calls = 0

    async def run(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """``fn(*args, **kwargs)`` in a stepping thread, batched with the other calls of
        this turn of the loop. Not cancelled half-way: a world must not be left mid-step
        while its lock is handed to the next caller."""
        loop = asyncio.get_running_loop()
        future: asyncio.Future[T] = loop.create_future()
        self._batch.append((functools.partial(fn, *args, **kwargs), future))
        if len(self._batch) == 1:
            loop.call_soon(self._hand_over, loop)
        with anyio.CancelScope(shield=True):
            result = await future
        return result

    def _hand_over(self, loop: asyncio.AbstractEventLoop) -> None:
        batch, self._batch = self._batch, []
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="giveway-step")
        self.batches += 1
        self.calls += len(batch)
        if self.threads == 1:
            self._pool.submit(_run_batch, loop, batch)
            return
        share = math.ceil(len(batch) / self.threads)  # one part per thread
        for start in range(0, len(batch), share):
            self._pool.submit(_run_batch, loop, batch[start : start + share])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False)  # queued batches still settle
            self._pool = None


def _run_batch(loop: asyncio.AbstractEventLoop, batch: list[Call]) -> None:
    """In a stepping thread: every call of the batch, then all results back in one go."""
    outcomes: list[tuple[asyncio.Future[Any], Any, BaseException | None]] = []
    for call, future in batch:
        try:
            outcomes.append((future, call(), None))
        except BaseException as error:  # noqa: BLE001 - handed to the caller, not lost
            outcomes.append((future, None, error))
    with contextlib.suppress(RuntimeError):  # the loop closed (shutdown): nobody waits
        loop.call_soon_threadsafe(_settle, outcomes)


def _settle(outcomes: list[tuple[asyncio.Future[Any], Any, BaseException | None]]) -> None:
    for future, result, error in outcomes:
        if future.done():
            continue
        if error is None:
            future.set_result(result)
        else:
            future.set_exception(error)

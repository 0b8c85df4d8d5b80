"""The stepper (server/stepper.py): the calls of one turn of the loop go to the stepping
thread as one batch; each caller gets its own result or its own error, in order."""

from __future__ import annotations

import asyncio
import threading

import anyio
import pytest

from server.stepper import Stepper, aligned_tick


def test_calls_of_one_turn_are_one_batch_and_each_caller_gets_its_own_result():
    stepper = Stepper(threads=1)
    ran: list[tuple[int, str]] = []

    def step(k: int) -> int:
        ran.append((k, threading.current_thread().name))
        if k == 3:
            raise ValueError("world 3 broke")
        return k * k

    async def main() -> list[object]:
        calls = [stepper.run(step, k) for k in range(8)]
        return await asyncio.gather(*calls, return_exceptions=True)

    results = asyncio.run(main())
    stepper.close()
    assert [k for k, _ in ran] == list(range(8))  # in the order they were asked for
    assert {name for _, name in ran} == {"giveway-step_0"}  # never on the loop's thread
    assert (stepper.batches, stepper.calls) == (1, 8)
    assert isinstance(results[3], ValueError)  # only its own caller fails
    assert [r for k, r in enumerate(results) if k != 3] == [k * k for k in range(8) if k != 3]


def test_later_turns_are_later_batches():
    stepper = Stepper(threads=1)

    async def main() -> None:
        for k in range(3):
            assert await stepper.run(lambda k=k: k + 1) == k + 1

    asyncio.run(main())
    stepper.close()
    assert (stepper.batches, stepper.calls) == (3, 3)


def test_a_call_is_not_abandoned_when_its_caller_is_cancelled():
    """A world must not be left mid-step: the caller waits for the step to finish."""
    stepper = Stepper(threads=1)
    started, finished = threading.Event(), threading.Event()

    def slow_step() -> str:
        started.set()
        threading.Event().wait(0.2)
        finished.set()
        return "stepped"

    async def main() -> None:
        async with anyio.create_task_group() as group:  # a session's, as in session_loop
            group.start_soon(stepper.run, slow_step)
            while not started.is_set():
                await anyio.sleep(0.005)
            group.cancel_scope.cancel()
        assert finished.is_set()  # the cancellation waited for the step

    anyio.run(main)
    stepper.close()


@pytest.mark.parametrize("now", [0.0, 0.01, 0.049, 0.05, 123.456])
def test_sessions_at_one_rate_share_their_ticks(now: float):
    tick = aligned_tick(now, 0.05)
    assert now < tick <= now + 0.05
    assert abs(tick / 0.05 - round(tick / 0.05)) < 1e-9

"""The bot client stops at the protocol's refusals (44xx closes) and retries the rest.

A stand-in WebSocket server on a loopback port closes every connection with a given
code; ``BotParticipant.play_run`` must raise ``BotError`` naming the code at once for
any 44xx (4429: its message budget is spent; reconnecting would only spend the next
one), and keep reconnecting, until its timeout, for anything else.
"""

from __future__ import annotations

import asyncio
import time

import pytest
from websockets.asyncio.server import ServerConnection, serve

from server.bot_client import BotError, BotParticipant, is_fatal_close
from sim.operators import bot_operator


async def refusing_server(code: int, reason: str) -> tuple[object, int, list[int]]:
    seen: list[int] = []

    async def handler(ws: ServerConnection) -> None:
        seen.append(1)
        await ws.close(code, reason)

    server = await serve(handler, "127.0.0.1", 0)
    port = next(iter(server.sockets)).getsockname()[1]
    return server, port, seen


def play_against(code: int, reason: str, timeout_s: float) -> tuple[BaseException | None, int]:
    async def scenario() -> tuple[BaseException | None, int]:
        server, port, seen = await refusing_server(code, reason)
        bot = BotParticipant(
            f"http://127.0.0.1:{port}",
            "a" * 32,
            bot_operator("hawk", seed=0),
            reconnect_timeout_s=timeout_s,
        )
        try:
            await asyncio.wait_for(bot.play_run(), timeout=timeout_s + 10)
        except BotError as error:
            return error, len(seen)
        finally:
            server.close()  # type: ignore[attr-defined]
        return None, len(seen)

    return asyncio.run(scenario())


@pytest.mark.parametrize(
    ("code", "words"),
    [
        (4429, "more messages than its budget"),
        (4400, "malformed"),
        (4409, "another window"),
        (4499, "refused"),  # a 44xx this client does not know yet is a refusal too
    ],
)
def test_a_44xx_close_stops_the_bot_at_once(code: int, words: str) -> None:
    started = time.monotonic()
    error, connections = play_against(code, "too many messages", timeout_s=20.0)
    assert isinstance(error, BotError)
    assert str(code) in str(error) and words in str(error)
    assert connections == 1  # no reconnect
    assert time.monotonic() - started < 10  # not the 20 s reconnect timeout


def test_other_closes_are_retried_until_the_timeout() -> None:
    error, connections = play_against(4000, "going away", timeout_s=1.5)
    assert isinstance(error, BotError) and "could not reach" in str(error)
    assert connections > 1


def test_fatal_codes() -> None:
    assert all(is_fatal_close(code) for code in (4400, 4401, 4403, 4404, 4409, 4413, 4429))
    assert not any(is_fatal_close(code) for code in (None, 1000, 1001, 1011, 1012, 4000, 4500))

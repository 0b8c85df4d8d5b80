"""A bot participant: plays a whole study through the real HTTP and WebSocket path.

Used by ``giveway bots`` (demo data, tests) and ``bench/server.py`` (load). The bot is a
client like the participant's page: it gives consent, connects to ``/ws/run/{token}``,
answers each ``decision_request`` with a scripted operator (``sim.operators``), and
connects again for the next run until the study hands out a completion code. A dropped
connection (e.g. a server restart) is retried until ``reconnect_timeout_s`` passes.
"""

from __future__ import annotations

import asyncio
import json
import ssl
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import httpx
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake

from server.frames import FrameDecoder
from sim.features import DecisionRequest
from sim.operators import Operator

# Every 44xx close is the server refusing this client for good (docs/protocol.md): the
# bot stops with the code's meaning instead of reconnecting. Other codes (a restart, a
# proxy going away) are retried until reconnect_timeout_s.
CLOSE_MEANINGS = {
    4400: "a message was malformed",
    4401: "the token is not a participant link",
    4403: "consent was not given",
    4404: "no participant has this link",
    4409: "nothing left to play, or the run was opened in another window",
    4413: "a message was too large",
    4429: "the connection sent more messages than its budget allows",
}
FATAL_CLOSE_CODES = frozenset(range(4400, 4500))


def is_fatal_close(code: int | None) -> bool:
    """True for the protocol's refusals (44xx), after which reconnecting cannot help."""
    return code is not None and code in FATAL_CLOSE_CODES


def close_message(code: int, reason: str) -> str:
    meaning = CLOSE_MEANINGS.get(code, "the server refused the client")
    return f"server closed the run with {code} ({meaning})" + (f": {reason}" if reason else "")


FRAME_PREFIX = '{"type":"frame"'  # how server/frames.py starts every frame

_tls: ssl.SSLContext | None = None


def _tls_context() -> ssl.SSLContext:
    """One TLS context for every bot: httpx builds a new one per client otherwise
    (~50 ms of CPU: a hundred bots starting together stalled their own event loop)."""
    global _tls
    if _tls is None:
        _tls = ssl.create_default_context()
    return _tls


class BotError(RuntimeError):
    """The server refused the bot for good (a fatal close code or an HTTP error)."""


@dataclass
class BotStats:
    """What one bot saw: for the CLI's summary and the benchmark."""

    token: str
    runs: int = 0
    decisions: int = 0
    frames: int = 0
    frame_bytes: list[int] = field(default_factory=list)  # each frame's size on the wire
    sim_time_s: float = 0.0  # simulated seconds streamed (the last frame's clock per run)
    streaming_s: float = 0.0  # wall time the world was running (frames flowing)
    ack_ms: list[float] = field(default_factory=list)  # decision sent -> ack received
    reconnects: int = 0
    completion_code: str | None = None
    run_ends: list[dict[str, Any]] = field(default_factory=list)

    @property
    def frame_rate(self) -> float:
        return self.frames / self.streaming_s if self.streaming_s > 0 else 0.0


# Called for every message the bot receives (tests use it to watch or to stop the bot).
Observer = Callable[[dict[str, Any]], None]


class BotParticipant:
    """Plays one participant's study; ``await bot.play()``."""

    def __init__(
        self,
        base_url: str,
        token: str,
        operator: Operator,
        *,
        speed: float = 1.0,
        reconnect_timeout_s: float = 30.0,
        observer: Observer | None = None,
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self.token = token
        self.operator = operator
        self.speed = speed
        self.reconnect_timeout_s = reconnect_timeout_s
        self.observer = observer
        self.stats = BotStats(token=token)
        self._see: Callable[[dict[str, Any]], None] | None = getattr(operator, "see", None)
        self._client: httpx.AsyncClient | None = None  # one per play(), for its requests

    @property
    def ws_url(self) -> str:
        scheme, rest = self.base_url.split("://", 1)
        return f"{'wss' if scheme == 'https' else 'ws'}://{rest}/ws/run/{self.token}"

    async def play(self, max_runs: int | None = None) -> BotStats:
        """Consents, then plays run after run until the study is completed."""
        async with httpx.AsyncClient(timeout=30, verify=_tls_context()) as client:
            self._client = client
            try:
                state = await self._http("POST", "/consent")
                while not state["completed"] and (max_runs is None or self.stats.runs < max_runs):
                    await self.play_run()
                    state = await self._http("GET", "")
            finally:
                self._client = None
        self.stats.completion_code = state.get("completion_code")
        return self.stats

    async def play_run(self) -> dict[str, Any]:
        """Plays the current run to its end (reconnecting on drops); its run_end message."""
        deadline = time.monotonic() + self.reconnect_timeout_s
        while True:
            try:
                async with connect(self.ws_url, compression=None, open_timeout=10) as ws:
                    end = await self._stream(ws)
                    deadline = time.monotonic() + self.reconnect_timeout_s
                    if end is not None:
                        self.stats.runs += 1
                        self.stats.run_ends.append(end)
                        return end
            except ConnectionClosed as closed:
                self._raise_if_refused(closed)
            except (TimeoutError, OSError, InvalidHandshake):
                pass  # the server is (re)starting
            if time.monotonic() > deadline:
                raise BotError(f"could not reach {self.ws_url} for {self.reconnect_timeout_s} s")
            self.stats.reconnects += 1
            await asyncio.sleep(0.2)

    @staticmethod
    def _raise_if_refused(closed: ConnectionClosed) -> None:
        code = closed.rcvd.code if closed.rcvd is not None else None
        if code is not None and is_fatal_close(code):
            reason = closed.rcvd.reason if closed.rcvd is not None else ""
            raise BotError(close_message(code, reason)) from None

    async def _stream(self, ws: ClientConnection) -> dict[str, Any] | None:
        if self.speed != 1.0:
            await ws.send(json.dumps({"type": "speed", "speed": self.speed}))
        running_since: float | None = None  # from the first frame: opening may replay
        sent_at: float | None = None
        decoder: FrameDecoder | None = None
        watching = self.observer is not None or self._see is not None
        async for raw in ws:
            if not watching and isinstance(raw, str) and raw.startswith(FRAME_PREFIX):
                # A blind bot only counts frames: don't parse 20 a second (the benchmark
                # runs its bots on the server's machine).
                self.stats.frames += 1
                self.stats.frame_bytes.append(len(raw))
                if running_since is None and sent_at is None:
                    running_since = time.monotonic()
                continue
            message = json.loads(raw)
            if self.observer is not None:
                self.observer(message)
            kind = message["type"]
            if kind == "map":
                decoder = FrameDecoder(message["draw"])  # frames are deltas per connection
            elif kind == "frame":
                self.stats.frames += 1
                self.stats.frame_bytes.append(len(raw))
                if self._see is not None and decoder is not None:
                    self._see(decoder.decode(message))  # a perceptual operator watches the page
                if running_since is None and sent_at is None:
                    running_since = time.monotonic()
            elif kind == "decision_request":
                if running_since is not None:
                    self.stats.streaming_s += time.monotonic() - running_since
                    running_since = None
                sent_at = time.monotonic()
                await ws.send(json.dumps(self._decision(message)))
            elif kind == "ack":
                if sent_at is not None and not message.get("duplicate"):
                    self.stats.ack_ms.append(1000.0 * (time.monotonic() - sent_at))
                    self.stats.decisions += 1
                sent_at = None
                running_since = time.monotonic()
            elif kind == "error":
                raise BotError(f"server refused a bot message: {message}")
            elif kind == "run_end":
                metrics = message.get("metrics", {})
                self.stats.sim_time_s += float(metrics.get("mission_time_s", 0.0))
                if running_since is not None:
                    self.stats.streaming_s += time.monotonic() - running_since
                return dict(message)
        if ws.close_code is not None and is_fatal_close(ws.close_code):  # closed "cleanly"
            raise BotError(close_message(ws.close_code, ws.close_reason or ""))
        return None

    def _decision(self, message: dict[str, Any]) -> dict[str, Any]:
        request = DecisionRequest.from_json(message["request"])
        decision = {
            "type": "decision",
            "decision_index": message["decision_index"],
            "move": self.operator.decide(request),
            "operator": self.operator.name,
        }
        reaction = getattr(self.operator, "last_reaction_time_ms", None)
        if reaction is not None:  # operators with a reaction-time distribution report it
            decision["reaction_time_ms"] = round(float(reaction), 1)
        return decision

    async def _http(self, method: str, path: str) -> dict[str, Any]:
        url = f"{self.base_url}/api/participant/{self.token}{path}"
        deadline = time.monotonic() + self.reconnect_timeout_s
        client = self._client
        if client is None:  # called outside play()
            async with httpx.AsyncClient(timeout=30, verify=_tls_context()) as own:
                self._client = own
                try:
                    return await self._http(method, path)
                finally:
                    self._client = None
        while True:
            try:
                response = await client.request(method, url)
                break
            except httpx.TransportError as error:  # the server is (re)starting
                if time.monotonic() > deadline:
                    raise BotError(f"could not reach {url} ({error!r})") from None
                await asyncio.sleep(0.2)
        if response.status_code != 200:
            raise BotError(f"{method} {url}: {response.status_code} {response.text}")
        state: dict[str, Any] = response.json()
        return state

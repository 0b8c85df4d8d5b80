"""The WebSocket run loop: stream a run's world, pause at each game, commit, ack, resume.

One connection drives one run (docs/protocol.md). The world advances off the event loop,
by as many physics steps as wall time (times the bot speed-up) has passed since the last
frame; a frame is sent after each advance. When a game needs the robot's move, the loop
stops advancing, sends a ``decision_request`` without the payoffs, and waits. A decision
is committed to the database (``LiveRun.submit``) before it is acknowledged and before the
world moves again.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import anyio
from starlette.websockets import WebSocket, WebSocketDisconnect, WebSocketState

from server.frames import FrameEncoder, draw_config
from server.live_runs import RunHandle, snapshot_hash
from server.model_decider import ModelDecider
from server.protocol import MessageBudget, ProtocolClose, parse_message
from server.stepper import Stepper, aligned_tick
from sim.features import MOVES, DecisionRequest
from study.errors import (
    DecisionConflict,
    InvalidDecision,
    LeaseLost,
    NotPending,
    RunFinished,
    WrongGame,
)

# Close codes for fatal protocol errors (recoverable ones get an "error" message); the
# message-level ones (4400, 4413, 4429) are in server/protocol.py.
CLOSE_BAD_TOKEN = 4401  # the token cannot be a participant token
CLOSE_CONSENT = 4403  # consent not given yet
CLOSE_UNKNOWN = 4404  # no participant has this token
CLOSE_CONFLICT = 4409  # nothing left to play, or another connection took over the run

MAX_REACTION_MS = 3_600_000.0  # an hour: anything longer is not a reaction time
CATCH_UP_FRAMES = 3  # after a stall, advance at most this many frames' worth at once


@dataclass
class LoopConfig:
    snapshot_hz: float
    max_message_bytes: int
    max_speed: float  # 1.0 for a participant's page; settings.max_bot_speed for bots
    run_info: dict[str, Any]  # index, scenario, practice: echoed in the "map" message
    messages_per_s: float = 20.0  # the connection's message budget (server/protocol.py)
    message_burst: int = 200


def decision_request_message(
    request: DecisionRequest, state_hash: str, run_index: int, *, reveal: bool = False
) -> str:
    """The prompt for a game. A person never sees the payoffs (as in the paper); a bot's
    scripted operator decides from them, so ``reveal`` adds the whole request."""
    message: dict[str, Any] = {
        "type": "decision_request",
        "run_index": run_index,
        "decision_index": request.decision_index,
        "conflict_index": request.conflict_index,
        "game_index": request.game_index,
        "opponents": list(request.opponents),
        "sim_time": request.sim_time,
        "state_hash": state_hash,
    }
    if reveal:
        message["request"] = request.to_json()
    return json.dumps(message)


def error_message(code: str, message: str) -> str:
    return json.dumps({"type": "error", "code": code, "message": message})


class RunSession:
    """Drives one run over one WebSocket until the run ends or the client leaves."""

    def __init__(
        self,
        websocket: WebSocket,
        handle: RunHandle,
        config: LoopConfig,
        on_run_end: Callable[[], None] = lambda: None,
        stepper: Stepper | None = None,
        decider: ModelDecider | None = None,
    ) -> None:
        self.decider = decider  # the study's model condition (server/model_decider.py)
        self.ws = websocket
        self.stepper = stepper  # the threads stepping worlds (server/stepper.py)
        self.on_run_end = on_run_end
        self.handle = handle
        self.config = config
        self.speed = 1.0
        self.resume = asyncio.Event()
        self.ended = False
        self.frames = FrameEncoder()  # this connection's lean frames (server/frames.py)
        self.budget = MessageBudget(per_second=config.messages_per_s, burst=config.message_burst)

    async def serve(self, stop: asyncio.Event) -> None:
        """Runs until the run ends, the client leaves, or ``stop`` is set (taken over)."""
        closing: ProtocolClose | None = None
        try:
            await self._start()
            async with anyio.create_task_group() as group:
                group.start_soon(self._ticker, group.cancel_scope)
                group.start_soon(self._receiver, group.cancel_scope)
                group.start_soon(self._watch_takeover, stop, group.cancel_scope)
                if self.decider is not None:
                    group.start_soon(self.decider.drive, self)
        except* ProtocolClose as group:
            closing = group.exceptions[0]  # type: ignore[assignment]
        except* WebSocketDisconnect:
            pass
        except* LeaseLost:  # another process took the run over (study/leases.py)
            closing = ProtocolClose(CLOSE_CONFLICT, "this run was opened in another window")
        if closing is not None:
            await self._close(closing.code, closing.reason)
        elif stop.is_set() and not self.ended:
            await self._close(CLOSE_CONFLICT, "this run was opened in another window")

    async def _start(self) -> None:
        handle = self.handle
        live = handle.live
        if not handle.map_message:
            geometry = await handle.call(live.map_geometry)
            info = {"type": "map", "run": self.config.run_info, **geometry}
            info["draw"] = draw_config(live.config)
            handle.map_message = json.dumps(info, separators=(",", ":"))
        await self.ws.send_text(handle.map_message)
        view = await handle.call(live.frame_view)
        await self.ws.send_text(self.frames.encode(view))
        pending = live.pending
        if pending is not None:
            await self._announce(pending, await handle.call(live.snapshot))
        else:
            self.resume.set()

    async def _announce(self, request: DecisionRequest, snapshot: dict[str, Any]) -> None:
        self.handle.announced = request
        self.resume.clear()
        if self.decider is not None and await self.decider.announce(self, request, snapshot):
            return
        run_index = int(self.config.run_info.get("index", 0))
        reveal = self.handle.decided_by == "bot"
        message = decision_request_message(
            request, snapshot_hash(snapshot), run_index, reveal=reveal
        )
        await self.ws.send_text(message)

    async def _watch_takeover(self, stop: asyncio.Event, scope: anyio.CancelScope) -> None:
        await stop.wait()
        scope.cancel()

    async def _ticker(self, scope: anyio.CancelScope) -> None:
        interval = 1.0 / self.config.snapshot_hz
        live = self.handle.live
        dt = live.world.dt
        owed = 0.0  # physics steps owed to wall time
        last = time.monotonic()
        next_tick = aligned_tick(last, interval)
        while True:
            if not self.resume.is_set():
                await self.resume.wait()
                last = time.monotonic()
                next_tick = aligned_tick(last, interval)
                owed = 0.0
            now = time.monotonic()
            owed += (now - last) * self.speed / dt
            owed = min(owed, CATCH_UP_FRAMES * interval * self.speed / dt)
            last = now
            steps = max(1, math.floor(owed))
            owed -= steps
            event, snapshot, frame = await self.handle.call(
                self._advance, steps, stepper=self.stepper
            )
            await self.ws.send_text(frame)
            if live.done:
                await self._end_run(event)
                scope.cancel()
                return
            if isinstance(event, DecisionRequest) and snapshot is not None:
                await self._announce(event, snapshot)
                continue
            delay = next_tick - time.monotonic()
            next_tick += interval
            if delay > 0:
                await anyio.sleep(delay)
            else:
                next_tick = aligned_tick(time.monotonic(), interval)  # behind: don't burst

    def _advance(self, steps: int) -> tuple[Any, dict[str, Any] | None, str]:
        """Runs in a stepping thread: advance (stores the run when it ends), encode the
        frame; the whole snapshot only for a game's prompt (its state hash)."""
        live = self.handle.live
        event = live.advance(max_steps=steps)
        frame = self.frames.encode(live.frame_view())
        snapshot = live.snapshot() if isinstance(event, DecisionRequest) else None
        return event, snapshot, frame

    async def _end_run(self, end: Any) -> None:
        self.ended = True
        self.on_run_end()
        outcome = getattr(end, "outcome", None)
        message = {"type": "run_end", "outcome": outcome, "metrics": getattr(end, "metrics", {})}
        await self.ws.send_text(json.dumps(message, default=str))
        await self._close(1000, "run complete")

    async def _receiver(self, scope: anyio.CancelScope) -> None:
        while True:
            message = await self.ws.receive()
            if message["type"] == "websocket.disconnect":
                scope.cancel()
                return
            await self._dispatch(self._parse(message))

    def _parse(self, message: Mapping[str, Any]) -> dict[str, Any]:
        self.budget.spend()
        return parse_message(message, max_bytes=self.config.max_message_bytes)

    async def _dispatch(self, message: dict[str, Any]) -> None:
        kind = message.get("type")
        if kind == "decision":
            await self._on_decision(message)
        elif kind == "speed":
            await self._on_speed(message)
        elif kind == "ping":
            await self.ws.send_text('{"type":"pong"}')
        else:
            await self.ws.send_text(error_message("unknown_type", f"unknown type {kind!r}"))

    async def _on_speed(self, message: dict[str, Any]) -> None:
        speed: Any = message.get("speed")
        if self.config.max_speed <= 1.0:
            await self._error("forbidden", "only bot sessions change speed")
            return
        if not (_is_number(speed) and 0 < speed <= self.config.max_speed):
            limit = self.config.max_speed
            await self._error("invalid_speed", f"speed must be in (0, {limit}]")
            return
        self.speed = float(speed)
        await self.ws.send_text(json.dumps({"type": "speed", "speed": self.speed}))

    async def _on_decision(self, message: dict[str, Any]) -> None:
        index = message.get("decision_index")
        move = message.get("move")
        reaction = message.get("reaction_time_ms")
        run_index = message.get("run_index", self.config.run_info.get("index"))
        operator = message.get("operator")
        if not isinstance(index, int) or isinstance(index, bool) or index < 0:
            await self._error("invalid_message", "decision_index must be a non-negative integer")
        elif move not in MOVES:
            await self._error("invalid_move", 'move must be "C" or "D"')
        elif reaction is not None and not _is_reaction_time(reaction):
            await self._error("invalid_reaction_time", "reaction_time_ms must be a number of ms")
        elif run_index != self.config.run_info.get("index"):
            await self._error("wrong_run", "that decision belongs to another run")
        elif operator is not None and not (isinstance(operator, str) and len(operator) <= 100):
            await self._error("invalid_message", "operator must be a short string")
        elif self.decider is not None and not self.decider.allow_override:
            # The model decides in this study; a participant's move is never stored as theirs.
            await self._error("forbidden", "in this study the robot decides by itself")
        else:
            reaction_ms = None if reaction is None else float(reaction)
            await self._decide(index, move, reaction_ms, operator)

    async def _decide(
        self, index: int, move: str, reaction_ms: float | None, operator: str | None
    ) -> None:
        handle = self.handle
        live = handle.live
        duplicate = index < live.decisions_applied
        announced = handle.announced
        if not duplicate and (announced is None or announced.decision_index != index):
            await self._error("not_pending", f"no game {index} is waiting for a move")
            return
        try:
            await handle.call(
                live.submit,
                index,
                move,
                decided_by=handle.decided_by,
                operator=operator if handle.decided_by == "bot" else None,
                reaction_time_ms=reaction_ms if handle.decided_by == "human" else None,
            )
        except DecisionConflict:
            await self._error("already_decided", f"game {index} was already decided otherwise")
            return
        except (NotPending, WrongGame, RunFinished):
            await self._error("not_pending", f"no game {index} is waiting for a move")
            return
        except InvalidDecision as invalid:
            await self._error("invalid_message", str(invalid))
            return
        ack: dict[str, Any] = {"type": "ack", "decision_index": index}
        if duplicate:
            ack["duplicate"] = True  # a repeat (e.g. its ack was lost): nothing changed
        else:
            handle.announced = None
        await self.ws.send_text(json.dumps(ack))
        if not duplicate:
            self.resume.set()

    async def _error(self, code: str, message: str) -> None:
        await self.ws.send_text(error_message(code, message))

    async def _close(self, code: int, reason: str) -> None:
        if self.ws.client_state == WebSocketState.CONNECTED:
            with contextlib.suppress(RuntimeError):  # the client went away meanwhile
                await self.ws.close(code=code, reason=reason)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _is_reaction_time(value: Any) -> bool:
    return _is_number(value) and 0 <= value <= MAX_REACTION_MS

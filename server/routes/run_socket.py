"""``/ws/run/{token}``: the WebSocket that plays a participant's current run."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import anyio.to_thread
from fastapi import APIRouter, WebSocket
from sqlalchemy.orm import Session, sessionmaker

import study
from server.deps import is_bot, token_is_well_formed
from server.live_runs import LiveRunRegistry
from server.model_decider import load_decider
from server.session_loop import (
    CLOSE_BAD_TOKEN,
    CLOSE_CONFLICT,
    CLOSE_CONSENT,
    CLOSE_UNKNOWN,
    LoopConfig,
    RunSession,
)
from server.settings import Settings
from study.errors import NotFound, RunFinished

router = APIRouter()


@dataclass(frozen=True)
class Seat:
    """Who is connecting and which run they play (read in one short transaction)."""

    consented: bool
    bot: bool
    run: dict[str, Any] | None  # id, index, scenario, practice; None when all are done


def find_seat(factory: sessionmaker[Session], token: str) -> Seat | None:
    with factory() as session:
        participant = study.participant_for_token(session, token=token)
        if participant is None:
            return None
        study.touch_participant(session, participant_id=participant.id)
        if participant.consented_at is None:
            return Seat(consented=False, bot=is_bot(participant), run=None)
        run = study.current_run(session, participant=participant)
        info = None
        if run is not None:
            info = {
                "id": run.id,
                "index": run.position,
                "scenario": run.scenario,
                "practice": run.is_practice,
            }
        return Seat(consented=True, bot=is_bot(participant), run=info)


@router.websocket("/ws/run/{token}")
async def run_socket(websocket: WebSocket, token: str) -> None:
    # Accept first: a close before accepting would reach the client as a bare HTTP 403.
    await websocket.accept()
    settings: Settings = websocket.app.state.settings
    if not token_is_well_formed(token):
        await websocket.close(CLOSE_BAD_TOKEN, "this is not a participant link")
        return
    factory = websocket.app.state.session_factory
    seat = await anyio.to_thread.run_sync(find_seat, factory, token)
    if seat is None:
        await websocket.close(CLOSE_UNKNOWN, "no participant has this link")
        return
    if not seat.consented:
        await websocket.close(CLOSE_CONSENT, "consent first")
        return
    if seat.run is None:
        await websocket.close(CLOSE_CONFLICT, "every run of this study is done")
        return
    registry: LiveRunRegistry = websocket.app.state.registry
    run_id = int(seat.run["id"])
    try:
        handle = await registry.handle(run_id, decided_by="bot" if seat.bot else "human")
        lease = handle.live.lease  # this connection's (study/leases.py)
    except (RunFinished, NotFound):  # finished between the lookup and now
        await websocket.close(CLOSE_CONFLICT, "this run is over")
        return
    config = LoopConfig(
        snapshot_hz=settings.snapshot_hz,
        max_message_bytes=settings.max_message_bytes,
        max_speed=settings.max_bot_speed if seat.bot else 1.0,
        run_info=seat.run,
        # Bots may play at a speed-up, so their budget refills that much faster.
        messages_per_s=settings.ws_messages_per_s * (settings.max_bot_speed if seat.bot else 1.0),
        message_burst=settings.ws_message_burst,
    )
    decider = await anyio.to_thread.run_sync(load_decider, factory, run_id)
    stop = await handle.take_over()
    try:
        session = RunSession(
            websocket,
            handle,
            config,
            on_run_end=lambda: registry.discard(run_id),
            stepper=registry.stepper,
            decider=decider,
        )
        await session.serve(stop)
    finally:
        await registry.release(handle, stop, lease)

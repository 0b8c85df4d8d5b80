"""The participant's REST API: their state (consent, runs, progress, code) and consent."""

from __future__ import annotations

from functools import partial
from typing import Any

import anyio.to_thread
from fastapi import APIRouter, Request
from sqlalchemy.orm import Session

import study
from server.deps import end_read, get_participant, session_factory
from study.models import Participant, Run
from study.panels import completion_link

router = APIRouter(prefix="/api/participant", tags=["participant"])


def run_summary(run: Run) -> dict[str, Any]:
    return {
        "index": run.position,
        "scenario": run.scenario,
        "practice": run.is_practice,
        "status": run.status,
    }


def condition_name(decider: str, allow_override: bool) -> str:
    if decider != "model":
        return "human"
    return "model-override" if allow_override else "model"


def participant_state(session: Session, participant: Participant) -> dict[str, Any]:
    """What the page needs to pick its screen (docs/protocol.md, "State")."""
    runs = study.participant_runs(session, participant=participant)
    current = study.current_run(session, participant=participant)
    done, total = study.progress(session, participant=participant)
    record = participant.study
    state: dict[str, Any] = {
        "study": {
            "id": record.id,
            "name": record.name,
            "instructions": record.instructions,
            "consent_text": record.consent_text,
            # Who decides at each game, so the page can say so: "human", "model" (the
            # participant watches) or "model-override" (they may answer within a window).
            "condition": condition_name(record.decider, record.allow_override),
            # Online panels: where to go when done (code filled in) or when leaving.
            "completion_url": completion_link(
                record.completion_url, participant.completion_code, participant.external_label
            )
            if current is None
            else None,
            "return_url": record.return_url,
            "idle_reminder_s": record.idle_reminder_s,
        },
        "consent_given": participant.consented_at is not None,
        "runs": [run_summary(run) for run in runs],
        "progress": {"done": done, "total": total},
        "current_run": None if current is None else run_summary(current),
        "completed": current is None,
        "completion_code": participant.completion_code if current is None else None,
    }
    end_read(session)  # FastAPI serialises the answer in another thread: let the connection go
    return state


def _answer(request: Request, token: str, *, consent: bool) -> dict[str, Any]:
    with session_factory(request)() as session:
        participant = get_participant(token, session)
        if consent:
            participant = study.record_consent(session, participant_id=participant.id)
        return participant_state(session, participant)


# The participant's two routes do all their work in one worker thread: as plain
# dependencies and a sync route, FastAPI hopped to the pool four times a request, and a
# burst of participants (a class starting together) queued behind each other at every
# hop, so nobody was answered until nearly everybody was (server.deps.end_read).


@router.get("/{token}")
async def get_state(token: str, request: Request) -> dict[str, Any]:
    return await anyio.to_thread.run_sync(partial(_answer, request, token, consent=False))


@router.post("/{token}/consent")
async def give_consent(token: str, request: Request) -> dict[str, Any]:
    return await anyio.to_thread.run_sync(partial(_answer, request, token, consent=True))

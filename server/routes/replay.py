"""``GET /api/runs/{id}/replay``: a stored run rebuilt for playback (``study.replay_view``).

Users may replay the runs of studies they may access (owner, collaborator, admin); a
participant's token only their own runs.
A finished run never changes, so its encoded playback is cached (a few runs).
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict

from fastapi import APIRouter, Query, Response

from server.auth import ActorDep, forbidden
from server.deps import RowId, SessionDep
from server.http_errors import answer_errors
from study.models import RUN_DONE_STATUSES, Participant
from study.ownership import study_for_user
from study.plan import get_run
from study.replay_view import replay_run

router = APIRouter(tags=["replay"])

CACHE_RUNS = 8
# Keyed by database too: one process may serve (or test) several databases.
_cache: OrderedDict[tuple[str, int, float], bytes] = OrderedDict()
_cache_lock = threading.Lock()


@router.get(
    "/api/runs/{run_id}/replay",
    responses={200: {"content": {"application/json": {}}, "description": "the playback"}},
)
def replay(
    run_id: RowId,
    session: SessionDep,
    actor: ActorDep,
    frame_every_s: float = Query(0.25, ge=0.0, le=10.0, description="0: frames at games only"),
) -> Response:
    """Frames, and at each game its state, the move taken and the hidden payoffs."""
    with answer_errors():
        run = get_run(session, run_id=run_id)
    if isinstance(actor, Participant):
        if run.participant_id != actor.id:
            raise forbidden("not your run")
    else:
        with answer_errors():
            study_for_user(session, study_id=run.study_id, user=actor)
    database = session.get_bind().engine.url.render_as_string(hide_password=True)
    key = (database, run_id, frame_every_s)
    with _cache_lock:
        body = _cache.get(key)
    if body is None:
        with answer_errors():
            playback = replay_run(session, run_id=run_id, frame_every_s=frame_every_s)
        body = json.dumps(playback, separators=(",", ":"), default=str).encode()
        if run.status in RUN_DONE_STATUSES:
            with _cache_lock:
                _cache[key] = body
                while len(_cache) > CACHE_RUNS:
                    _cache.popitem(last=False)
    return Response(body, media_type="application/json")

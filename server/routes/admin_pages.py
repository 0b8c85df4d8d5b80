"""The experimenters' pages (static shells; data comes from the API) and the open link.

``/o/{token}?label=…`` is a study's open link: each visit gets a participant
(``study.open_links``) and is redirected to that participant's ``/p/{token}`` page.  A
cookie remembers the visitor's participant, so a reload does not make another one.
"""

from __future__ import annotations

import html

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse, Response

from server.client_address import client_address
from server.deps import SessionDep, SettingsDep
from server.rate_limits import AddressRateLimit
from server.settings import STATIC_DIR, Settings
from study.errors import InvalidStudy, NotFound, StudyClosed
from study.open_links import LabelInUse, study_for_open_token, visit_open_link
from study.participants import StudyFull

OPEN_COOKIE_PREFIX = "gw_open_"  # + study id: the visitor's participant token
OPEN_COOKIE_AGE_S = 30 * 24 * 3600
NO_STORE = {"Cache-Control": "no-store"}
LABEL_IN_USE_TEXT = (
    "Someone with this ID is already taking part, in another browser. If that was you,"
    " please continue in that browser. If you cannot, ask the experimenter to release"
    " your ID, then open your link again."
)


def open_link_limit(request: Request, settings: Settings) -> AddressRateLimit:
    """The app's open-link rate limit (made on first use from the settings)."""
    state = request.app.state
    limit: AddressRateLimit | None = getattr(state, "open_link_limit", None)
    if limit is None:
        limit = state.open_link_limit = AddressRateLimit(
            per_minute=settings.open_link_visits_per_minute, name="open_link"
        )
    return limit


router = APIRouter(include_in_schema=False)


@router.get("/login")
def login_page() -> FileResponse:
    return FileResponse(STATIC_DIR / "login.html", headers=NO_STORE)


@router.get("/admin")
def admin_page() -> FileResponse:
    # One page; its views are hash routes (#/studies, #/jobs, …); the API checks access.
    return FileResponse(STATIC_DIR / "admin.html", headers=NO_STORE)


def _message(status: int, title: str, text: str) -> HTMLResponse:
    body = (
        '<!doctype html><html lang="en"><head><meta charset="utf-8"><title>giveway</title>'
        '<link rel="stylesheet" href="/static/css/giveway.css"></head><body><main>'
        f"<h2>{html.escape(title)}</h2><p>{html.escape(text)}</p></main></body></html>"
    )
    return HTMLResponse(body, status_code=status, headers=NO_STORE)


@router.get("/o/{token}")
def open_link(token: str, request: Request, session: SessionDep, settings: SettingsDep) -> Response:
    """A visit of a study's open link: a new participant, or the visitor's own again.

    The visitor's label (a panel's participant id) is the URL parameter named by the
    study's ``panel_param`` (``label`` unless set, e.g. ``PROLIFIC_PID``); what a known
    label leads to is ``study.open_links.visit_open_link``'s takeover rule. Visits are
    rate-limited per client address, across all the deployment's processes (429 with
    ``Retry-After``).
    """
    wait = open_link_limit(request, settings).retry_after_s(
        session, client_address(request, settings.trusted_proxy_networks)
    )
    if wait:
        page = _message(429, "Too many visits", f"Please try again in {wait} seconds.")
        page.headers["Retry-After"] = str(wait)
        return page
    found = study_for_open_token(session, token=token)
    known = request.cookies.get(f"{OPEN_COOKIE_PREFIX}{found.id}") if found else None
    label = request.query_params.get(found.panel_param) if found else None
    try:
        visit = visit_open_link(session, token=token, label=label, known_token=known)
    except NotFound:
        return _message(404, "This link does not work", "No study has this link.")
    except StudyFull:
        return _message(409, "This study is full", "It has all the participants it needs.")
    except StudyClosed:
        return _message(409, "This study is closed", "It takes no new participants.")
    except LabelInUse:
        return _message(409, "This ID has already started", LABEL_IN_USE_TEXT)
    except InvalidStudy as error:
        return _message(422, "This link does not work", str(error))
    response = RedirectResponse(f"/p/{visit.token}", status_code=303, headers=NO_STORE)
    response.set_cookie(
        f"{OPEN_COOKIE_PREFIX}{visit.participant.study_id}",
        visit.token,
        max_age=OPEN_COOKIE_AGE_S,
        httponly=True,
        secure=request.url.scheme == "https",
        samesite="lax",
        path="/o/",
    )
    return response

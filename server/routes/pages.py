"""HTML pages (served from ``static/``) and the health check."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import FileResponse

from server.settings import STATIC_DIR

router = APIRouter()


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html")


@router.get("/p/{token}", include_in_schema=False)
def participant_page(token: str) -> FileResponse:
    # The page reads its token from the URL and asks the API; a bad token shows there.
    return FileResponse(STATIC_DIR / "participant.html", headers={"Cache-Control": "no-store"})


@router.get("/api/health")
def health() -> dict[str, str]:
    return {"status": "ok"}

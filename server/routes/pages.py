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


@router.get("/favicon.ico", include_in_schema=False)
def favicon() -> FileResponse:
    # Browsers ask for it on every page; the pages also link the same SVG.
    return FileResponse(
        STATIC_DIR / "favicon.svg",
        media_type="image/svg+xml",
        headers={"Cache-Control": "public, max-age=86400"},
    )


@router.get("/api/health")
def health() -> dict[str, str]:
    return {"status": "ok"}

"""The FastAPI application: ``create_app(settings)`` builds it, its lifespan migrates."""

from __future__ import annotations

import sys
import threading
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any

import anyio.to_thread
from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles
from starlette.middleware.trustedhost import TrustedHostMiddleware

from server.http_errors import ERROR_RESPONSES
from server.live_runs import LiveRunRegistry
from server.routes import (
    admin_pages,
    auth,
    data,
    figures,
    jobs,
    pages,
    participant,
    replay,
    run_socket,
    studies,
    users,
)
from server.security_headers import SecurityHeaders
from server.settings import STATIC_DIR, Settings, get_settings
from server.valid_text import ValidText


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app for ``settings`` (default: from the environment).

    Starting it (the lifespan) runs the database migrations, then opens the engine the
    routes use through ``server.deps``.
    """
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from study import db

        settings.data_dir.mkdir(parents=True, exist_ok=True)
        # The loop's turns and the commits wait for the GIL behind the stepping thread.
        sys.setswitchinterval(settings.thread_switch_ms / 1000)
        url = settings.resolved_database_url
        await anyio.to_thread.run_sync(db.upgrade, url)
        engine = db.make_engine(url)
        app.state.session_factory = db.make_session_factory(engine)
        # The first World of a process builds the market's grids and distance fields
        # (seconds); do it now, in the background, rather than in a participant's face.
        warmed = threading.Event()
        threading.Thread(
            target=_warm_up, args=(warmed,), name="giveway-warm-up", daemon=True
        ).start()
        app.state.registry = LiveRunRegistry(
            _run_opener(app, warmed),
            simulation_threads=settings.simulation_threads,
            session_factory=app.state.session_factory,  # run leases (study/leases.py)
        )
        try:
            yield
        finally:
            app.state.registry.stepper.close()
            engine.dispose()

    app = FastAPI(
        title="giveway", lifespan=lifespan, docs_url="/api/docs", openapi_url="/api/openapi.json"
    )
    app.state.settings = settings
    app.dependency_overrides[get_settings] = lambda: settings
    app.include_router(pages.router)
    app.include_router(participant.router, responses=ERROR_RESPONSES)
    app.include_router(run_socket.router)
    app.include_router(jobs.router, responses=ERROR_RESPONSES)
    app.include_router(figures.router, responses=ERROR_RESPONSES)
    app.include_router(auth.router, responses=ERROR_RESPONSES)
    app.include_router(studies.router, responses=ERROR_RESPONSES)
    app.include_router(data.router, responses=ERROR_RESPONSES)
    app.include_router(replay.router, responses=ERROR_RESPONSES)
    app.include_router(users.router, responses=ERROR_RESPONSES)
    app.include_router(admin_pages.router)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.add_middleware(ValidText)
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=settings.allowed_host_names or ["*"])
    app.add_middleware(SecurityHeaders)  # outermost: also on the 400 of an unknown host
    return app


WARM_UP_WAIT_S = 60.0  # a run opened during warm-up waits for it rather than redo it


def _warm_up(done: threading.Event) -> None:
    from sim import World, scenario_config

    try:
        World(scenario_config("a")).reset(seed=0)
    finally:
        done.set()


def _run_opener(app: FastAPI, warmed: threading.Event) -> Callable[[int], Any]:
    from study.runs import LiveRun

    def open_run(run_id: int) -> LiveRun:
        warmed.wait(WARM_UP_WAIT_S)
        return LiveRun.open(app.state.session_factory, run_id)

    return open_run

"""``giveway serve``: migrate the database, then run the web app with uvicorn.

``--workers N`` (default: the machine's cores) runs N app processes on one port; any of
them serves any participant, and a run is driven by whichever holds its lease
(study/leases.py). The job consumer is started once, by this process, not per worker.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from fastapi import FastAPI

WS_MAX_BYTES = 1 << 20  # the protocol layer's hard cap; the app closes 4413 above 4 KiB


def serve(
    host: Annotated[
        str | None, typer.Option(help="interface to listen on (default: settings)")
    ] = None,
    port: Annotated[int | None, typer.Option(help="port (default: settings, 8000)")] = None,
    workers: Annotated[
        int | None,
        typer.Option(min=1, envvar="GIVEWAY_WORKERS", help="app processes (default: cores)"),
    ] = None,
) -> None:
    """Run the migrations, start the app and print its URL (Ctrl+C stops it)."""
    import uvicorn

    from server.app import create_app
    from server.consumer import supervised_consumer
    from server.settings import get_settings
    from study import upgrade

    base = get_settings()
    updates = {k: v for k, v in (("host", host), ("port", port)) if v is not None}
    settings = base.model_copy(update=updates)
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade(settings.resolved_database_url)  # before listening: a bad database fails here
    processes = workers or os.cpu_count() or 1
    typer.echo(
        f"giveway is serving at {settings.base_url}/ (database migrated, "
        f"{processes} worker{'s' if processes > 1 else ''})",
        err=True,
    )
    app: FastAPI | str = "server.commands.serve:worker_app"  # each worker builds its own
    if processes == 1:
        app = create_app(settings)
    else:  # the workers read their settings from the environment
        os.environ.update(GIVEWAY_HOST=settings.host, GIVEWAY_PORT=str(settings.port))
    with supervised_consumer(settings):  # the job consumer, a supervised child process
        uvicorn.run(
            app,
            factory=processes > 1,
            workers=processes,
            host=settings.host,
            port=settings.port,
            ws_max_size=WS_MAX_BYTES,
            ws_per_message_deflate=False,  # frames are small; compressing 25 a second costs CPU
            log_level="info",
            access_log=False,
            # uvicorn would believe X-Forwarded-For from any local peer; the app reads it
            # only from GIVEWAY_TRUSTED_PROXIES (server/client_address.py).
            proxy_headers=False,
        )


def worker_app() -> FastAPI:
    """The app of one ``--workers`` process (uvicorn's factory); it dies with serve."""
    from server.app import create_app

    _die_with_parent()
    return create_app()


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_parent() -> None:
    """A worker outliving a SIGKILLed serve would keep the port and drive runs unseen:
    ask Linux to kill it when its parent dies (elsewhere the supervisor stops it)."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() == 1:  # the parent died before the request took effect
        os._exit(1)


def register(app: typer.Typer) -> None:
    app.command("serve")(serve)

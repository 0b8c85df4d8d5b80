"""``giveway serve``: migrate the database, then run the web app with uvicorn."""

from __future__ import annotations

from typing import Annotated

import typer

WS_MAX_BYTES = 1 << 20  # the protocol layer's hard cap; the app closes 4413 above 4 KiB


def serve(
    host: Annotated[
        str | None, typer.Option(help="interface to listen on (default: settings)")
    ] = None,
    port: Annotated[int | None, typer.Option(help="port (default: settings, 8000)")] = None,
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
    typer.echo(f"giveway is serving at {settings.base_url}/ (database migrated)", err=True)
    with supervised_consumer(settings):  # the job consumer, a supervised child process
        uvicorn.run(
            create_app(settings),
            host=settings.host,
            port=settings.port,
            ws_max_size=WS_MAX_BYTES,
            ws_per_message_deflate=False,  # frames are small; compressing 25 a second costs CPU
            log_level="info",
            access_log=False,
        )


def register(app: typer.Typer) -> None:
    app.command("serve")(serve)

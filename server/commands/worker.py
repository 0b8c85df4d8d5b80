"""``giveway worker``: run a job consumer for the configured queue (multi-machine mode)."""

from __future__ import annotations

from typing import Annotated

import typer


def worker(
    workers: Annotated[
        int,
        typer.Option(
            min=1, max=64, help="jobs run at once in this process (NEAT reproducible only at 1)"
        ),
    ] = 1,
) -> None:
    """Take jobs from GIVEWAY_QUEUE_URL and run them on GIVEWAY_DATABASE_URL's data.

    Ctrl+C stops after the running jobs; SIGTERM stops at once (those jobs fail).
    """
    from server.consumer import queue_config, run_consumer
    from server.settings import get_settings
    from study import upgrade
    from study.queue import queue_kind

    settings = get_settings()
    config = queue_config(settings)
    try:
        kind = queue_kind(config.queue_url)
    except ValueError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from error
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade(settings.resolved_database_url)
    typer.echo(
        f"giveway worker: {kind} queue {config.name!r}, models in {config.artifacts}", err=True
    )
    run_consumer(settings, workers=workers)


def register(app: typer.Typer) -> None:
    app.command("worker")(worker)

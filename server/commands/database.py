"""The database session every CLI command opens (not a command itself)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import typer
from sqlalchemy.orm import Session

from server.settings import get_settings
from study.db import make_engine, make_session_factory, upgrade
from study.errors import StudyError


@contextmanager
def cli_session() -> Iterator[Session]:
    """A session on the configured database, migrated first; study errors end the command."""
    url = get_settings().resolved_database_url
    upgrade(url)
    engine = make_engine(url)
    try:
        with make_session_factory(engine)() as session:
            yield session
    except StudyError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    finally:
        engine.dispose()

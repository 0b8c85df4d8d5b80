"""A fresh database per test for the server and browser tests: SQLite or PostgreSQL."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from tests.databases import throwaway_postgres

BACKENDS = ["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)]


@contextmanager
def fresh_database(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """The URL of an empty database for ``request.param`` (a ``BACKENDS`` entry).

    PostgreSQL gets a throw-away ``giveway_server_<random>`` database, dropped afterwards
    (skipped locally when no server runs, a failure in CI, via ``postgres_url``).
    """
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'giveway.sqlite3'}"
        return
    with throwaway_postgres(request.getfixturevalue("postgres_url"), "giveway_server") as url:
        yield url

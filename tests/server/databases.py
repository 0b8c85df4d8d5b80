"""A fresh database per test for the server and browser tests: SQLite or PostgreSQL."""

from __future__ import annotations

import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from sqlalchemy import create_engine, make_url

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
    base = request.getfixturevalue("postgres_url")
    name = f"giveway_server_{secrets.token_hex(6)}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.exec_driver_sql(f'CREATE DATABASE "{name}"')
    try:
        yield make_url(base).set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as connection:
            connection.exec_driver_sql(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        admin.dispose()

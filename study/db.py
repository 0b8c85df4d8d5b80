"""Database settings, engines, sessions and migrations.

The database URL comes from ``GIVEWAY_DATABASE_URL``; without it the app uses an SQLite
file ``giveway.sqlite3`` in ``GIVEWAY_DATA_DIR`` (default ``./data``, created on demand).
Tables are made only by the Alembic migrations in the ``migrations`` package:
:func:`upgrade` runs them without any ``alembic.ini``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from sqlalchemy import Engine, create_engine, event, make_url
from sqlalchemy.orm import Session, sessionmaker

DATABASE_URL_ENV = "GIVEWAY_DATABASE_URL"
DATA_DIR_ENV = "GIVEWAY_DATA_DIR"
DEFAULT_DATA_DIR = "data"
SQLITE_FILE = "giveway.sqlite3"
SQLITE_BUSY_TIMEOUT_MS = 10_000  # how long a writer waits for SQLite's lock before failing


def data_dir(env: Mapping[str, str] | None = None) -> Path:
    """The data directory (``GIVEWAY_DATA_DIR``, default ``./data``), created if missing."""
    env = os.environ if env is None else env
    path = Path(env.get(DATA_DIR_ENV) or DEFAULT_DATA_DIR).resolve()
    path.mkdir(parents=True, exist_ok=True)
    return path


def database_url(env: Mapping[str, str] | None = None) -> str:
    """``GIVEWAY_DATABASE_URL`` or the SQLite file in the data directory."""
    env = os.environ if env is None else env
    url = env.get(DATABASE_URL_ENV)
    if url:
        return url
    return f"sqlite:///{data_dir(env) / SQLITE_FILE}"


def is_sqlite(url: str) -> bool:
    return make_url(url).get_backend_name() == "sqlite"


def make_engine(url: str | None = None, *, foreign_keys: bool = True, **kwargs: Any) -> Engine:
    """An engine for ``url`` (default :func:`database_url`).

    SQLite connections get WAL mode (readers never block the writer), a busy timeout and
    enforced foreign keys.  Migrations pass ``foreign_keys=False``: SQLite's batch mode
    rebuilds tables by copy-and-drop, and dropping a parent table with foreign keys on
    would cascade into its children.
    """
    url = url or database_url()
    if not is_sqlite(url):
        kwargs.setdefault("pool_pre_ping", True)
        return create_engine(url, **kwargs)
    database = make_url(url).database or ""
    in_memory = database in ("", ":memory:") or database.startswith("file::memory:")
    if not in_memory:
        Path(database).parent.mkdir(parents=True, exist_ok=True)
    connect_args = dict(kwargs.pop("connect_args", {}))
    connect_args.setdefault("check_same_thread", False)
    connect_args.setdefault("timeout", SQLITE_BUSY_TIMEOUT_MS / 1000)
    engine = create_engine(url, connect_args=connect_args, **kwargs)

    @event.listens_for(engine, "connect")
    def _sqlite_pragmas(dbapi_connection: Any, connection_record: Any) -> None:
        cursor = dbapi_connection.cursor()
        if not in_memory:
            cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute(f"PRAGMA foreign_keys={'ON' if foreign_keys else 'OFF'}")
        cursor.close()

    return engine


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    """Sessions whose objects stay readable after the services commit."""
    return sessionmaker(bind=engine, expire_on_commit=False)


def alembic_config(url: str | None = None) -> Config:
    """A programmatic Alembic config: the ``migrations`` package and ``url``; no ini file."""
    import migrations

    cfg = Config()
    cfg.set_main_option("script_location", str(Path(migrations.__file__).parent))
    # ConfigParser interpolates '%': URL-encoded passwords must be escaped.
    cfg.set_main_option("sqlalchemy.url", (url or database_url()).replace("%", "%%"))
    return cfg


def upgrade(url: str | None = None, revision: str = "head") -> None:
    """Create or update every table of the database at ``url`` (idempotent)."""
    command.upgrade(alembic_config(url), revision)


def downgrade(url: str | None = None, revision: str = "base") -> None:
    """Migrate the database at ``url`` down to ``revision`` (default: drop everything)."""
    command.downgrade(alembic_config(url), revision)


def current_revision(url: str | None = None) -> str | None:
    """The migration revision the database at ``url`` is at (None: never migrated)."""
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            return MigrationContext.configure(connection).get_current_revision()
    finally:
        engine.dispose()

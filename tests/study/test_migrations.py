"""The migrations are the only way tables are made: from empty, twice, and back down."""

from __future__ import annotations

from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from sim.features import FEATURE_NAMES
from study.db import (
    alembic_config,
    current_revision,
    data_dir,
    database_url,
    downgrade,
    make_engine,
    make_session_factory,
    upgrade,
)
from study.models import Base, Study

# Every table of the models, each made by a migration; HEAD is the newest revision file.
TABLES = set(Base.metadata.tables)
HEAD = sorted(
    p.name.split("_")[0]
    for p in (Path(__file__).parents[2] / "migrations" / "versions").glob("[0-9]*.py")
)[-1]


def _tables(url: str) -> set[str]:
    engine = make_engine(url)
    try:
        return set(inspect(engine).get_table_names()) - {"alembic_version"}
    finally:
        engine.dispose()


def test_upgrade_from_empty_builds_every_table_as_the_models_say(db_url: str) -> None:
    assert _tables(db_url) == set()
    upgrade(db_url)
    assert current_revision(db_url) == HEAD
    assert _tables(db_url) == TABLES
    engine = make_engine(db_url)
    try:
        columns = [c["name"] for c in inspect(engine).get_columns("decisions")]
        assert [c for c in columns if c in FEATURE_NAMES] == list(FEATURE_NAMES)
        with engine.connect() as connection:
            diff = compare_metadata(MigrationContext.configure(connection), Base.metadata)
        assert diff == []
    finally:
        engine.dispose()


def test_upgrade_twice_is_a_no_op_and_keeps_data(db_url: str) -> None:
    upgrade(db_url)
    engine = make_engine(db_url)
    with make_session_factory(engine)() as session:
        session.add(Study(name="kept", scenario_order=["a"], runs_per_scenario=1, practice=False))
        session.commit()
    upgrade(db_url)
    assert current_revision(db_url) == HEAD
    with make_session_factory(engine)() as session:
        assert [s.name for s in session.query(Study)] == ["kept"]
    engine.dispose()


def test_downgrade_to_base_drops_everything_and_upgrade_rebuilds(db_url: str) -> None:
    upgrade(db_url)
    downgrade(db_url, "base")
    assert current_revision(db_url) is None
    assert _tables(db_url) == set()
    upgrade(db_url)
    assert _tables(db_url) == TABLES


def test_sqlite_runs_in_wal_mode_with_foreign_keys_and_a_busy_timeout(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'sub' / 'giveway.sqlite3'}"
    upgrade(url)
    engine = make_engine(url)
    with engine.connect() as connection:
        assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert connection.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert connection.exec_driver_sql("PRAGMA busy_timeout").scalar_one() >= 1000
    engine.dispose()


def test_sqlite_enforces_foreign_keys(tmp_path: Path) -> None:
    from sqlalchemy.exc import IntegrityError

    from study.models import Participant

    url = f"sqlite:///{tmp_path / 'giveway.sqlite3'}"
    upgrade(url)
    engine = make_engine(url)
    with make_session_factory(engine)() as session:
        session.add(Participant(study_id=999, token_hash="0" * 64))
        with pytest.raises(IntegrityError):
            session.commit()
    engine.dispose()


def test_database_url_comes_from_the_environment(tmp_path: Path) -> None:
    env = {"GIVEWAY_DATABASE_URL": "postgresql+psycopg://u@h/db"}
    assert database_url(env) == "postgresql+psycopg://u@h/db"
    env = {"GIVEWAY_DATA_DIR": str(tmp_path / "new")}
    assert database_url(env) == f"sqlite:///{tmp_path / 'new' / 'giveway.sqlite3'}"
    assert (tmp_path / "new").is_dir()
    assert data_dir({"GIVEWAY_DATA_DIR": str(tmp_path)}) == tmp_path.resolve()


def test_percent_signs_in_urls_survive_the_alembic_config() -> None:
    url = "postgresql+psycopg://u:p%40ss@h/db"
    assert alembic_config(url).get_main_option("sqlalchemy.url") == url

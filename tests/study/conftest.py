"""Fixtures for the storage tests: each test gets a freshly migrated database.

Every database-backed test runs twice: on an SQLite file and on a throw-away PostgreSQL
database (``giveway_test_<random>``, created through the ``test`` database and dropped
afterwards; skipped locally when no PostgreSQL runs, a failure in CI).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from sim.features import FEATURE_NAMES, DecisionRequest
from study.db import make_engine, make_session_factory, upgrade
from study.models import Run
from tests.databases import throwaway_postgres


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def db_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """An empty database (no tables yet), on SQLite or PostgreSQL."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'giveway.sqlite3'}"
        return
    with throwaway_postgres(request.getfixturevalue("postgres_url"), "giveway_test") as url:
        yield url


@pytest.fixture
def engine(db_url: str) -> Iterator[Engine]:
    """An engine on the database after ``upgrade()`` (the migrations, never create_all)."""
    upgrade(db_url)
    engine = make_engine(db_url)
    yield engine
    engine.dispose()


@pytest.fixture
def sessions(engine: Engine) -> sessionmaker[Session]:
    return make_session_factory(engine)


@pytest.fixture
def session(sessions: sessionmaker[Session]) -> Iterator[Session]:
    with sessions() as session:
        yield session


RequestFactory = Callable[..., DecisionRequest]


@pytest.fixture
def make_request() -> RequestFactory:
    """Real DecisionRequests with made-up, non-round numbers for a stored run."""

    def build(
        run: Run,
        decision_index: int,
        *,
        conflict_index: int = 0,
        game_index: int = 0,
        opponents: tuple[int, ...] = (4, 9),
        seed: int | None = None,
    ) -> DecisionRequest:
        features = {
            name: (decision_index + 1) * 1.37 + i / 3.0 + run.id * 0.001
            for i, name in enumerate(FEATURE_NAMES)
        }
        features["Nd"] = float(3 + decision_index % 4)
        return DecisionRequest(
            scenario=run.scenario,
            seed=run.seed if seed is None else seed,
            decision_index=decision_index,
            conflict_index=conflict_index,
            game_index=game_index,
            sim_time=0.1 + decision_index * 2.0 / 3.0,
            features=features,
            opponents=opponents,
            urgent=True,
        )

    return build

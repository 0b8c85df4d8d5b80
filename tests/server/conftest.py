"""Server test fixtures: an app on a fresh database (SQLite file or PostgreSQL), a study.

Every database-backed server test runs on both backends; PostgreSQL gets a throw-away
database per test (skipped locally when none runs, a failure in CI).
"""

from __future__ import annotations

import secrets
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, make_url, select
from sqlalchemy.orm import Session, sessionmaker

import study
from server.app import create_app
from server.settings import Settings
from study.models import Decision

# Short runs that still meet pedestrians early: few of them, a short time limit.
SHORT_RUNS = {"*": {"crowd_size": 8, "time_limit_s": 25.0}}


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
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


@pytest.fixture
def settings(database_url: str, tmp_path: Path) -> Settings:
    return Settings(data_dir=tmp_path / "data", database_url=database_url)


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture
def sessions(client: TestClient) -> sessionmaker[Session]:
    factory: sessionmaker[Session] = client.app.state.session_factory  # type: ignore[attr-defined]
    return factory


@dataclass
class StudyLinks:
    study_id: int
    tokens: list[str]
    participant_ids: list[int]


MakeStudy = Callable[..., StudyLinks]


@pytest.fixture
def make_study(sessions: sessionmaker[Session]) -> MakeStudy:
    """Creates a study with participants; ``bots=True`` labels them as bot participants."""

    def build(
        n: int = 1,
        *,
        scenarios: tuple[str, ...] = ("a",),
        practice: bool = False,
        bots: bool = False,
        overrides: dict[str, dict[str, float]] | None = None,
    ) -> StudyLinks:
        with sessions() as session:
            created = study.create_study(
                session,
                name="server test",
                scenarios=list(scenarios),
                practice=practice,
                consent_text="You agree.",
                instructions="Cross the market.",
                crowd_overrides=overrides if overrides is not None else SHORT_RUNS,
            )
            labels = [f"bot-test-{i}" if bots else None for i in range(n)]
            people = study.create_participants(
                session, study_id=created.id, n=n, external_labels=labels
            )
            return StudyLinks(created.id, [t for _, t in people], [p.id for p, _ in people])

    return build


@pytest.fixture
def stored(sessions: sessionmaker[Session]) -> Callable[[], list[tuple[object, ...]]]:
    """Reads (run id, decision index, label, decided_by, reaction ms) of every decision."""

    def read() -> list[tuple[object, ...]]:
        with sessions() as session:
            rows = session.execute(
                select(
                    Decision.run_id,
                    Decision.decision_index,
                    Decision.label,
                    Decision.decided_by,
                    Decision.reaction_time_ms,
                ).order_by(Decision.run_id, Decision.decision_index)
            )
            return [tuple(row) for row in rows]

    return read

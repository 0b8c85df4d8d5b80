"""Server test fixtures: an app on a fresh database (SQLite file or PostgreSQL), a study.

Every database-backed server test runs on both backends; PostgreSQL gets a throw-away
database per test (skipped locally when none runs, a failure in CI).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

import study
from server.app import create_app
from server.settings import Settings
from study.models import Decision
from tests.server.databases import BACKENDS, fresh_database

# Short runs that still meet pedestrians early: a moderate crowd (fewer leave some seeds
# without a single game once the crowd warms up for 10 s), a short time limit.
SHORT_RUNS = {"*": {"crowd_size": 40, "time_limit_s": 30.0}}


@pytest.fixture(params=BACKENDS)
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    with fresh_database(request, tmp_path) as url:
        yield url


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
                session, study_id=created.id, n=n, external_labels=labels, is_bot=bots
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

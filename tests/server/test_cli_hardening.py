"""The CLI: no bot participant left behind by an unreachable server; no empty scenarios."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import func, select
from typer.testing import CliRunner

import study
from server.cli import app
from server.settings import get_settings
from study.models import Participant, Study
from tests.live_server import free_port


@pytest.fixture
def database(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    url = f"sqlite:///{tmp_path / 'giveway.sqlite3'}"
    monkeypatch.setenv("GIVEWAY_DATABASE_URL", url)
    monkeypatch.setenv("GIVEWAY_DATA_DIR", str(tmp_path))
    get_settings.cache_clear()
    yield url
    get_settings.cache_clear()


def counts(url: str) -> tuple[int, int]:
    engine = study.make_engine(url)
    try:
        with study.make_session_factory(engine)() as session:
            studies = session.scalar(select(func.count()).select_from(Study)) or 0
            people = session.scalar(select(func.count()).select_from(Participant)) or 0
            return int(studies), int(people)
    finally:
        engine.dispose()


def test_study_create_refuses_an_empty_scenario(database: str) -> None:
    for scenarios in ("a,,b", "a,b,", ",a"):
        result = CliRunner().invoke(
            app, ["study", "create", "--name", "s", "--scenarios", scenarios, "--links", "1"]
        )
        assert result.exit_code != 0, result.output
        assert "empty scenario" in result.output
    study.upgrade(database)
    assert counts(database) == (0, 0)
    made = CliRunner().invoke(app, ["study", "create", "--name", "s", "--scenarios", "a, b"])
    assert made.exit_code == 0, made.output
    assert counts(database) == (1, 5)


def test_bots_against_an_unreachable_server_leave_no_participant(database: str) -> None:
    made = CliRunner().invoke(
        app, ["study", "create", "--name", "s", "--scenarios", "a", "--links", "0"]
    )
    assert made.exit_code == 0, made.output
    nobody = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    result = CliRunner().invoke(app, ["bots", "--study", "1", "--url", nobody])
    assert result.exit_code == 1
    assert "unreachable" in result.output and "no bot participant was made" in result.output
    assert counts(database) == (1, 0)


def test_a_bad_setting_is_named_in_one_line_not_a_traceback(
    database: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GIVEWAY_THREAD_SWITCH_MS", "0")
    monkeypatch.setenv("GIVEWAY_PORT", "web")
    get_settings.cache_clear()
    result = CliRunner().invoke(app, ["serve"])
    assert result.exit_code == 2
    assert "giveway: GIVEWAY_THREAD_SWITCH_MS=0: Input should be greater than 0" in result.output
    assert "giveway: GIVEWAY_PORT=web:" in result.output
    assert "Traceback" not in result.output

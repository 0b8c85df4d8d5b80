"""``giveway study create`` prints working links; ``giveway export`` writes the rows."""

from __future__ import annotations

import csv
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from server.cli import app
from server.settings import get_settings
from sim.features import DecisionRequest
from study import (
    EXPORT_COLUMNS,
    current_run,
    make_engine,
    make_session_factory,
    participant_for_token,
    participant_runs,
    record_decision,
)

RequestFactory = Callable[..., DecisionRequest]


@pytest.fixture
def cli_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    url = f"sqlite:///{tmp_path / 'cli.sqlite3'}"
    monkeypatch.setenv("GIVEWAY_DATABASE_URL", url)
    get_settings.cache_clear()
    yield url
    get_settings.cache_clear()


def test_create_prints_links_that_resolve_and_export_writes_rows(
    cli_env: str, tmp_path: Path, make_request: RequestFactory
) -> None:
    runner = CliRunner()
    result = runner.invoke(
        app,
        [
            "study",
            "create",
            "--name",
            "Pilot",
            "--scenarios",
            "a,b,d",
            "--runs-per-scenario",
            "2",
            "--no-practice",
            "--links",
            "5",
            "--base-url",
            "http://example.test:9000/",
        ],
    )
    assert result.exit_code == 0, result.output
    links = result.stdout.split()
    assert len(links) == 5 and all(link.startswith("http://example.test:9000/p/") for link in links)
    engine = make_engine(cli_env)
    with make_session_factory(engine)() as session:
        participant = participant_for_token(session, token=links[0].rsplit("/", 1)[1])
        assert participant is not None
        assert participant.study.scenario_order == ["a", "b", "d"]
        runs = participant_runs(session, participant=participant)
        assert [r.scenario for r in runs] == ["a", "a", "b", "b", "d", "d"]
        run = current_run(session, participant=participant)
        assert run is not None
        for index, move in enumerate("CDC"):
            record_decision(
                session,
                run_id=run.id,
                request=make_request(run, index),
                move=move,
                decided_by="human",
                reaction_time_ms=400.0,
            )
        study_id = participant.study_id
    engine.dispose()

    out = tmp_path / "decisions.csv"
    result = runner.invoke(
        app, ["export", "--study", str(study_id), "--format", "csv", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    with out.open() as file:
        rows = list(csv.DictReader(file))
    assert list(rows[0]) == list(EXPORT_COLUMNS)
    assert [r["label"] for r in rows] == ["C", "D", "C"]
    assert {r["scenario"] for r in rows} == {"a"}


def test_clear_errors_for_bad_input(cli_env: str) -> None:
    runner = CliRunner()
    result = runner.invoke(app, ["study", "create", "--name", "X", "--scenarios", "zz"])
    assert result.exit_code == 1 and "unknown scenario 'zz'" in result.output
    result = runner.invoke(app, ["export", "--study", "42"])
    assert result.exit_code == 1 and "no study 42" in result.output
    result = runner.invoke(app, ["export", "--format", "xls"])
    assert result.exit_code == 2 and "xls" in result.output

"""train() end to end: report.json, figures, model directories, score() and the CLI."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from learners.dataset import fingerprint, load_decisions, synthetic_decisions
from learners.figures import write_figures
from learners.models import load_model
from learners.training import score, train
from server.commands import learn

FIGURES = ("info_gain", "pca_scree", "rf_oob", "svm_grid", "neat_fitness", "neat_complexity")


@pytest.fixture(scope="module")
def data_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("data") / "decisions.csv"
    synthetic_decisions(200, seed=11).to_csv(path, index=False)
    return path


@pytest.fixture(scope="module")
def run(data_csv: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("run")
    calls: list[tuple[float, str]] = []
    report = train(
        data_csv,
        "all",
        out_dir=out,
        population=24,
        generations=4,
        seed=5,
        n_jobs=2,
        progress=lambda fraction, message: calls.append((fraction, message)),
    )
    report["_progress"] = calls
    return out, report


def test_report_json_holds_every_section(run: tuple[Path, dict[str, Any]], data_csv: Path) -> None:
    out, report = run
    on_disk = json.loads((out / "report.json").read_text())
    for key in ("info_gain", "pca", "rf", "svm", "neat", "cv", "confusion", "scenario_table"):
        assert key in on_disk, key
    X, y, meta = load_decisions(data_csv)
    assert on_disk["dataset"]["fingerprint"] == fingerprint(X, y, meta)
    assert on_disk["dataset"]["n_rows"] == 200
    assert on_disk["seeds"]["seed"] == 5 and on_disk["versions"]["scikit-learn"]
    assert [row["feature"] for row in on_disk["info_gain"]["features"][:2]] in (
        ["td", "ODC"],
        ["ODC", "td"],
    )
    assert sum(on_disk["pca"]["explained_variance_ratio"]) == pytest.approx(1.0)
    assert [r["n_estimators"] for r in on_disk["rf"]["oob_error"]] == list(range(10, 41, 5))
    assert np.asarray(on_disk["svm"]["cv_accuracy"]).shape == (12, 11)
    assert on_disk["cv"]["rf"]["accuracy"] >= 0.9 and on_disk["cv"]["svm"]["accuracy"] >= 0.9
    assert set(on_disk["confusion"]["cv"]) == {"rf", "svm"}
    assert set(on_disk["confusion"]["held_out"]) == {"rf", "svm", "neat"}
    assert set(on_disk["lopo"]) == {"rf", "svm"}


def test_table4_scores_held_out_decisions(run: tuple[Path, dict[str, Any]]) -> None:
    _, report = run
    table = report["scenario_table"]
    assert table["scenarios"] == ["a", "b", "c", "d"] and table["unseen"] == ["c"]
    assert report["dataset"]["n_held_out"] == sum(table["n"].values())
    for model in ("rf", "svm", "neat"):
        assert all(table["accuracy"][model][s] is not None for s in "abcd")
    assert table["accuracy"]["rf"]["c"] >= 0.85


def test_neat_curves_per_regime_and_the_simplification_champion(
    run: tuple[Path, dict[str, Any]],
) -> None:
    out, report = run
    neat = report["neat"]
    assert neat["chosen_regime"] == "simplification"
    assert set(neat["regimes"]) == {"complexification", "simplification", "blended"}
    for data in neat["regimes"].values():
        assert [h["generation"] for h in data["history"]] == [1, 2, 3, 4]
        assert {"champion_fitness", "mean_genome_size"} <= set(data["history"][0])
    chosen = json.loads((out / "neat" / "model.json").read_text())
    assert chosen["regime"] == "simplification" and chosen["learner"] == "neat"
    for regime in neat["regimes"]:
        assert (out / f"neat-{regime}" / "model.pkl").exists()


def test_figures_are_written_as_svg_and_png(run: tuple[Path, dict[str, Any]]) -> None:
    out, report = run
    for name in (*FIGURES, "confusion"):
        for fmt in ("svg", "png"):
            path = out / "figures" / f"{name}.{fmt}"
            assert path.stat().st_size > 1000, path
            assert f"figures/{name}.{fmt}" in report["figures"]
    assert (out / "figures" / "info_gain.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figures_are_reproducible_and_skip_absent_sections(
    run: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    _, report = run
    without_neat = {k: v for k, v in report.items() if k != "neat"}
    written = write_figures(without_neat, tmp_path / "a")
    assert "neat_fitness.svg" not in written and "rf_oob.svg" in written
    write_figures(without_neat, tmp_path / "b")
    svg = "svm_grid.svg"
    assert (tmp_path / "a" / svg).read_bytes() == (tmp_path / "b" / svg).read_bytes()


def test_progress_runs_from_zero_to_one(run: tuple[Path, dict[str, Any]]) -> None:
    _, report = run
    fractions = [f for f, _ in report["_progress"]]
    assert fractions[0] == 0.0 and fractions[-1] == pytest.approx(1.0)
    assert all(b >= a - 1e-12 for a, b in zip(fractions, fractions[1:], strict=False))
    messages = [m for _, m in report["_progress"]]
    assert any("NEAT simplification: generation 4/4" in m for m in messages)
    # The grid counts every cell and its folds (~100 training rows: the exhaustive grid).
    svm = [m for m in messages if m.startswith("SVM exhaustive: cells")]
    assert svm[0] == "SVM exhaustive: cells 1/132 · folds 10/1320"
    assert svm[-1] == "SVM exhaustive: cells 132/132 · folds 1320/1320"
    assert len(svm) == 132
    assert report["svm"]["search"]["kind"] == "exhaustive"
    assert report["svm"]["search"]["full_fits"] == 1320
    assert report["settings"]["backend"] == {
        "kind": "local",
        "n_jobs": 2,
        "address": None,
        "workers": 0,
    }


def test_saved_models_score_per_scenario(run: tuple[Path, dict[str, Any]], data_csv: Path) -> None:
    out, report = run
    table = score(out / "svm", data_csv)
    assert table["learner"] == "svm" and table["n_rows"] == 200
    assert table["unseen"] == ["c"]
    assert table["accuracy"]["svm"]["c"] == pytest.approx(
        report["scenario_table"]["accuracy"]["svm"]["c"]
    )
    meta = load_model(out / "rf").metadata
    assert meta["metrics"]["cv"]["accuracy"] == report["cv"]["rf"]["accuracy"]


def test_bad_requests_fail_clearly(data_csv: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="learner must be one of"):
        train(data_csv, "knn", out_dir=tmp_path)
    with pytest.raises(ValueError, match="regime must be one of"):
        train(data_csv, "neat", regime="random", out_dir=tmp_path)


def cli() -> typer.Typer:
    app = typer.Typer()
    learn.register(app)
    return app


def test_cli_train_and_score(data_csv: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "run"
    args = ["train", "--data", str(data_csv), "--learner", "rf", "--out", str(out), "--seed", "2"]
    result = runner.invoke(cli(), args)
    assert result.exit_code == 0, result.output
    assert "scene c (unseen)" in result.output and (out / "rf" / "model.pkl").exists()
    result = runner.invoke(cli(), ["score", "--model", str(out / "rf"), "--data", str(data_csv)])
    assert result.exit_code == 0, result.output
    assert "scene a" in result.output and "%" in result.output
    result = runner.invoke(cli(), ["score", "--model", str(out), "--data", str(data_csv)])
    assert result.exit_code == 1 and "pick one of" in result.output


def test_cli_reports_bad_tables(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    synthetic_decisions(20).drop(columns=["td"]).to_csv(path, index=False)
    args = ["train", "--data", str(path), "--learner", "rf", "--out", str(tmp_path / "o")]
    result = CliRunner().invoke(cli(), args)
    assert result.exit_code == 1 and "missing columns: td" in result.output

"""``giveway reproduce``: the protocol's data, the report's structure, IG ranking, the
leave-one-participant-out table, the consistency ceiling, determinism."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from learners.reproduce import PAPER, ReproduceConfig, reproduce
from learners.reproduce_data import SCENE_COLUMNS, Phase, crossing, record_phase, train_quotas
from server.cli import app
from sim.paper_operators import INFORMATIVE, UNINFORMATIVE


def test_training_quotas_follow_the_paper():
    assert train_quotas(303) == {"a": 137, "b": 136, "d": 30}
    for total in (10, 150, 303, 1000):
        quotas = train_quotas(total)
        assert sum(quotas.values()) == total
        assert "c" not in quotas
        assert (quotas["a"] + quotas["b"]) / total == pytest.approx(0.9, abs=0.05)


def test_crossings_are_seeded_and_spread_over_participants():
    phase = Phase("train", {"a": 100}, participants=12, seed=3)
    assert crossing(phase, "a", 4) == crossing(phase, "a", 4)
    assert {crossing(phase, "a", k).participant for k in range(12)} == set(range(12))
    seeds = {crossing(phase, s, k).world_seed for s in "abd" for k in range(12)}
    assert len(seeds) == 36
    test = Phase("test", {"a": 100}, participants=12, seed=3)
    assert crossing(test, "a", 0).world_seed != crossing(phase, "a", 0).world_seed
    with pytest.raises(ValueError):
        Phase("practice", {"a": 1}, participants=12, seed=0)


def test_a_phase_records_its_quota_from_whole_crossings():
    phase = Phase("test", {"d": 8}, participants=3, seed=1, min_crossings=0)
    frame = record_phase(phase)
    assert len(frame) == 8
    assert set(frame["scenario"]) == {"d"}
    assert set(frame["label"]) <= {"C", "D"}
    assert frame["participant"].str.fullmatch(r"p0[1-3]").all()
    assert (frame["phase"] == "test").all()
    assert frame.equals(record_phase(phase))
    assert set(SCENE_COLUMNS) <= set(frame.columns)  # perceptual rows keep their cues
    assert (frame["reaction_time_ms"] > 0).all()
    assert frame["operator"].str.fullmatch(r"perceptual-[0-2]").all()
    paper = record_phase(
        Phase("test", {"d": 8}, 3, seed=1, min_crossings=0, operators="paper-like")
    )
    assert paper["operator"].str.fullmatch(r"paper-like-[0-2]").all()
    with pytest.raises(ValueError, match="operators"):
        Phase("test", {"d": 8}, 3, seed=1, operators="people")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("reproduce") / "quick"
    result = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out), "--seed", "0"])
    assert result.exit_code == 0, result.output
    assert "Table 4" in result.output
    return out, json.loads((out / "report.json").read_text())


def test_quick_run_writes_both_reports_and_the_data(quick_run: tuple[Path, dict[str, Any]]):
    out, report = quick_run
    for name in ("report.json", "report.html", "timings.json", "decisions_train.csv"):
        assert (out / name).is_file()
    assert (out / "models" / "neat" / "model.json").is_file()
    timings = json.loads((out / "timings.json").read_text())
    assert timings["wall_s"] > 0
    text = (out / "report.json").read_text()
    assert "wall" not in text and "created" not in text  # wall clock lives in timings.json
    keys = ("config", "paper", "operators", "dataset", "info_gain", "pca", "rf", "svm", "neat")
    for key in (*keys, "table4", "lopo", "ceiling"):
        assert key in report
    assert report["config"]["quick"] is True
    assert report["config"]["operators"] == "perceptual"  # the default family
    assert report["operators"]["family"] == "perceptual"


def test_quick_run_follows_the_protocol(quick_run: tuple[Path, dict[str, Any]]):
    _, report = quick_run
    train, test = report["dataset"]["train"], report["dataset"]["test"]
    assert train["n"] == 303
    assert set(train["scenarios"]) == {"a", "b", "d"}
    share_ab = (train["scenarios"]["a"]["n"] + train["scenarios"]["b"]["n"]) / train["n"]
    assert share_ab == pytest.approx(0.9, abs=0.01)
    assert {s: v["n"] for s, v in test["scenarios"].items()} == dict.fromkeys("abcd", 30)
    assert len(report["operators"]["participants"]) == 12


def test_report_sections_sit_beside_the_papers(quick_run: tuple[Path, dict[str, Any]]):
    _, report = quick_run
    features = {row["feature"]: row for row in report["info_gain"]["features"]}
    assert len(features) == 13
    assert features["td"]["paper"] == 0.249 and features["Nd"]["paper"] == 0.0
    sizes = [row["n_estimators"] for row in report["rf"]["oob_error"]]
    assert sizes == list(range(10, 41, 5))
    assert report["rf"]["paper"] == {"best_n_estimators": 35, "best_oob_error": 0.2743}
    for model in ("rf", "svm"):
        entry = report["confusion"][model]
        assert entry["paper"]["matrix"] == PAPER["confusion"][model]
        assert sum(map(sum, entry["this_run"]["matrix"])) == 303
    grid = report["svm"]["cv_accuracy"]
    assert len(grid) == 12 and all(len(row) == 11 for row in grid)
    assert report["svm"]["paper"] == {"log2_C": 15, "log2_gamma": 3}
    neat = report["neat"]
    assert neat["chosen_regime"] == "simplification"
    for regime in ("complexification", "simplification", "blended"):
        history = neat["regimes"][regime]["history"]
        assert len(history) == report["config"]["generations"]
        assert {"champion_fitness", "mean_genome_size"} <= set(history[0])
    table = report["table4"]
    assert table["unseen"] == ["c"]
    for model in ("svm", "rf", "neat"):
        assert all(0.0 <= table["accuracy"][model][s] <= 1.0 for s in "abcd")
        assert table["paper"][model] == PAPER["table4"][model]


def test_perceptual_report_says_what_carries_the_decisions(
    quick_run: tuple[Path, dict[str, Any]],
):
    _, report = quick_run
    features = report["info_gain"]["features"]
    assert {row["role"] for row in features} == {"not read"}
    ranking = report["info_gain"]["ranking"]
    assert ranking["order"] == sorted(
        ranking["order"], key=lambda f: -next(r["info_gain"] for r in features if r["feature"] == f)
    )
    assert 0 <= ranking["paper_top5_in_top5"] <= 5
    # The delay is on the page, so the features built from it must carry information.
    gains = {row["feature"]: row["info_gain"] for row in features}
    assert max(gains["td"], gains["delta_mission"]) > 0.02
    proxies = {row["feature"]: row for row in report["info_gain"]["cue_proxies"]}
    assert set(proxies) == set(gains)
    assert proxies["td"]["cue"] == "delay_s" and proxies["td"]["spearman"] > 0.8
    pca = report["pca"]
    assert set(pca["input_features"]) == set(ranking["selected"])
    assert len(pca["components"]) == pca["n_components"] >= 1
    for component in pca["components"]:
        assert -1.0 <= component["correlation_with_D"] <= 1.0
        assert component["loadings"][0]["feature"] in pca["input_features"]


def test_leave_one_participant_out_covers_every_participant(
    quick_run: tuple[Path, dict[str, Any]],
):
    _, report = quick_run
    lopo = report["lopo"]
    assert set(lopo["models"]) == {"rf", "svm", "neat"}
    for entry in lopo["models"].values():
        per = entry["per_participant"]
        assert per.keys() == report["dataset"]["train"]["participants"].keys()
        assert sum(v["n"] for v in per.values()) == 303
        pooled = sum(v["accuracy"] * v["n"] for v in per.values()) / 303
        assert entry["accuracy"] == pytest.approx(pooled)
    assert lopo["paper_cv"]["rf"] == pytest.approx(227 / 303)
    assert lopo["neat_budget"] == {"population": 40, "generations": 8, "regime": "simplification"}


def test_the_ceiling_sets_each_learner_beside_each_operators_consistency(
    quick_run: tuple[Path, dict[str, Any]],
):
    _, report = quick_run
    ceiling = report["ceiling"]
    assert ceiling["scenario"] == "c"
    pooled, per = ceiling["pooled"], ceiling["per_participant"]
    assert pooled["n"] >= 30 and sum(v["n"] for v in per.values()) == pooled["n"]
    # Scripted operators with a few per cent of lapses and a logistic rule: consistent, not
    # deterministic; the rule's own favourite move is the better predictor of the two.
    assert 0.55 <= pooled["consistency"] < 1.0
    assert 0.5 < pooled["expected_consistency"] <= pooled["most_likely_move"] + 0.1
    assert set(pooled["learners"]) == {"svm", "rf", "neat", "rf_scene"}
    assert all(0.0 <= v <= 1.0 for v in pooled["learners"].values())
    assert pooled["learners"]["rf"] == pytest.approx(
        sum(v["learners"]["rf"] * v["n"] for v in per.values()) / pooled["n"]
    )
    assert ceiling["paper_table4"] == {m: PAPER["table4"][m]["c"] for m in ("svm", "rf", "neat")}


@pytest.fixture(scope="module")
def paper_like_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("reproduce") / "paper-like"
    return reproduce(out, ReproduceConfig.quick_look(seed=0, operators="paper-like"))


@pytest.mark.slow
def test_info_gain_ranks_the_paper_like_inputs_above_the_dropped_features(
    paper_like_run: dict[str, Any],
):
    report = paper_like_run
    assert report["operators"]["family"] == "paper-like"
    gains = {row["feature"]: row["info_gain"] for row in report["info_gain"]["features"]}
    ranked = sorted(gains, key=lambda f: -gains[f])
    assert ranked[0] in INFORMATIVE
    informative = sorted((gains[f] for f in INFORMATIVE), reverse=True)
    uninformative = sorted((gains[f] for f in UNINFORMATIVE), reverse=True)
    # Some dropped features are proxies of inputs here (RCD of RCC, delta_smax of td), so
    # the ranking is compared pairwise and by the mean, not feature by feature.
    pairs = [i > u for i in informative for u in uninformative]
    assert sum(pairs) / len(pairs) >= 0.5  # the inputs' mean rank is the better one
    assert sum(informative) >= 1.5 * sum(uninformative)
    assert report["info_gain"]["ranking"]["top_is_informative"] is True
    assert report["ceiling"]["pooled"]["n"] >= 30  # the ceiling works for this family too


def test_html_report_is_self_contained_and_labelled(quick_run: tuple[Path, dict[str, Any]]):
    out, _ = quick_run
    page = (out / "report.html").read_text()
    assert page.count("paper (human operators)") >= 8
    assert page.count("this run (scripted operators)") >= 8
    figures = re.findall(r'<img class="fig" alt="[^"]*" src="data:image/svg\+xml;base64,', page)
    assert len(figures) >= 6
    assert not re.search(r'(src|href)="(https?:|//|file:)', page)
    headings = ("Information gain", "OOB", "Confusion", "SVM grid", "Figures 3 and 4", "Table 4")
    assert all(heading in page for heading in headings)
    more = ("Principal components", "Leave one participant out", "own consistency")
    assert all(heading in page for heading in more)
    assert "scripted perceptual operators" in page


def test_an_unknown_family_is_refused_with_a_message(tmp_path: Path):
    args = ["reproduce", "--quick", "--out", str(tmp_path), "--operators", "people"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert "people" in result.output
    with pytest.raises(ValueError, match="operators"):
        ReproduceConfig(operators="people")


@pytest.mark.slow
def test_the_same_seed_gives_the_same_report(
    quick_run: tuple[Path, dict[str, Any]], tmp_path: Path
):
    out, _ = quick_run
    config = ReproduceConfig.quick_look(seed=0)
    reproduce(tmp_path, config, jobs=2)  # other jobs, same numbers
    assert (tmp_path / "report.json").read_text() == (out / "report.json").read_text()
    assert (tmp_path / "decisions_test.csv").read_text() == (out / "decisions_test.csv").read_text()

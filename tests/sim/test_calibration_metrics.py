"""The figures of bench/calibrate.py and the issue-11 targets, on hand-built runs."""

from __future__ import annotations

from typing import Any

import pytest

from bench import calibrate
from bench import calibration_metrics as cm


def game(conflict: int, rcc: float, rcd: float, rdc: float, rdd: float, label: str) -> dict:
    return {
        "conflict_index": conflict,
        "RCC": rcc,
        "RCD": rcd,
        "RDC": rdc,
        "RDD": rdd,
        "label": label,
    }


def test_a_head_on_encounter_is_hawk_dove_shaped() -> None:
    # Going on pays against a yielder (1 < 5); yielding pays against one who goes on (8 < 100).
    assert cm.hawk_dove_shaped(game(0, rcc=5, rcd=8, rdc=1, rdd=100, label="D"))


@pytest.mark.parametrize(
    ("rcc", "rcd", "rdc", "rdd"),
    [
        (5, 9, 1, 3),  # D dominates: cheaper whatever the opponent does
        (1, 2, 5, 100),  # C dominates
        (5, 8, 5, 100),  # a tie against a yielder is no gain
        (5, 8, 1, 8),  # nor against one who goes on
    ],
)
def test_games_that_are_not_hawk_dove(rcc: float, rcd: float, rdc: float, rdd: float) -> None:
    assert not cm.hawk_dove_shaped(game(0, rcc, rcd, rdc, rdd, "C"))


def test_a_flat_c_row() -> None:
    assert cm.flat_c_row(game(0, 4.0, 4.0 + 1e-9, 1, 9, "C"))
    assert not cm.flat_c_row(game(0, 4.0, 4.01, 1, 9, "C"))


def test_game_shares_over_a_run() -> None:
    rows = [
        game(0, 5, 8, 1, 100, "D"),  # Hawk-Dove
        game(0, 5, 5, 6, 9, "C"),  # not; RCC = RCD
        game(1, 5, 9, 1, 3, "D"),  # not
        game(2, 3, 3, 4, 5, "C"),  # not; RCC = RCD
    ]
    f = cm.game_figures(rows)
    assert f["hd_games"] == pytest.approx(1 / 4)
    assert f["hd_conflicts"] == pytest.approx(1 / 3)
    assert f["flat_c"] == pytest.approx(2 / 4)
    assert f["d_moves"] == pytest.approx(2 / 4)
    assert cm.game_figures([]) == {
        "hd_games": None,
        "hd_conflicts": None,
        "flat_c": None,
        "d_moves": None,
    }


def test_games_per_conflict_figures() -> None:
    f = cm.conflict_figures([1, 3, 8, 2], cap=8)
    assert f == {"games_median": 2.5, "single_game": 0.25, "capped": 0.25}
    assert cm.conflict_figures([], cap=8)["games_median"] is None


def metrics(**kw: Any) -> dict[str, Any]:
    base = {
        "outcome": "goal",
        "mission_time_s": 40.0,
        "time_delay_s": 3.0,
        "conflicts": 4,
        "games_per_conflict": [1, 2, 3, 8],
        "social_cost": 120.0,
        "contacts": 0,
    }
    return base | kw


def test_run_figures_per_crossing_and_per_conflict() -> None:
    f = cm.run_figures(metrics(), [game(0, 5, 8, 1, 100, "D")], cap=8)
    assert f["goal"] is True and f["social_per_crossing"] == 120.0
    assert f["social_per_conflict"] == 30.0
    assert f["games_median"] == 2.5 and f["capped"] == 0.25 and f["hd_games"] == 1.0
    none = cm.run_figures(metrics(conflicts=0, games_per_conflict=[], social_cost=0.0), [], cap=8)
    assert none["social_per_conflict"] is None and none["hd_games"] is None


def test_medians_over_seeds_skip_runs_without_a_figure() -> None:
    runs = [
        cm.run_figures(metrics(mission_time_s=t, outcome=o, contacts=c), [], cap=8)
        for t, o, c in [(40.0, "goal", 0), (50.0, "goal", 2), (240.0, "timeout", 1)]
    ]
    runs.append(
        cm.run_figures(metrics(conflicts=0, games_per_conflict=[], mission_time_s=38.0), [], 8)
    )
    s = cm.summarise(runs)
    assert s["runs"] == 4 and s["goal"] == 3 and s["contacts_total"] == 3
    assert s["mission_time"] == 45.0
    assert s["social_per_conflict"] == 30.0  # the run with no conflict has none
    assert s["hd_games"] is None  # no game anywhere


def test_cross_checks_name_what_the_world_counts_differently() -> None:
    rows = [game(0, 5, 8, 1, 100, "D"), game(0, 5, 5, 6, 9, "C"), game(1, 5, 8, 1, 100, "D")]
    agreeing = {"decisions": 3, "robot_d": 2, "hawk_dove_games": 2, "flat_c_row_games": 1}
    assert cm.cross_checks(metrics(**agreeing, conflicts_with_hawk_dove=2), rows) == []
    assert cm.cross_checks(metrics(), rows) == []  # a world that does not count them
    off = cm.cross_checks(metrics(**agreeing, conflicts_with_hawk_dove=1), rows)
    assert off == ["conflicts_with_hawk_dove: world 1, rows 2"]


def summary(**kw: Any) -> dict[str, Any]:
    base: dict[str, Any] = dict.fromkeys(cm.MEDIAN_FIGURES, 0.0)
    base.update(runs=10, goal=10, contacts_total=0)
    return base | kw


def passing_dense() -> dict[str, dict[str, Any]]:
    return {
        "hawk": summary(
            social_per_crossing=300, social_per_conflict=30, mission_time=40, time_delay=3
        ),
        "dove": summary(social_per_crossing=20, social_per_conflict=2, mission_time=80),
        "best-response": summary(
            social_per_crossing=100,
            social_per_conflict=10,
            mission_time=50,
            conflicts=11,
            games_median=3,
            single_game=0.15,
            capped=0.05,
            hd_games=0.4,
            hd_conflicts=0.7,
            d_moves=0.6,
        ),
    }


def test_a_dense_scenario_meeting_every_target() -> None:
    targets = cm.scenario_targets("b", passing_dense())
    assert len(targets) == 3 + 1 + 1 + 6
    assert all(t.ok for t in targets), [t.text for t in targets if not t.ok]
    for op in cm.OPERATORS:
        assert cm.verdict(t for t in targets if t.operator == op) == "ok"


def test_misses_are_named_in_the_verdict() -> None:
    s = passing_dense()
    s["best-response"]["social_per_conflict"] = 40.0  # above hawk's 30
    s["best-response"]["hd_games"] = 0.05
    s["hawk"]["time_delay"] = 0.0
    s["dove"]["contacts_total"] = 3
    targets = cm.scenario_targets("c", s)
    by_op = {op: cm.verdict(t for t in targets if t.operator == op) for op in cm.OPERATORS}
    assert by_op["best-response"] == "miss: social/conflict order, HD games"
    assert by_op["hawk"] == "miss: delay"
    assert by_op["dove"] == "miss: goal/contacts"
    assert "(2.0 < 40.0 < 30.0)" in next(
        t.text for t in targets if t.name == "social/conflict order"
    )


def test_sparse_scenarios_have_no_dense_targets_and_missing_figures_are_not_passes() -> None:
    s = passing_dense()
    s["best-response"]["social_per_conflict"] = None
    targets = cm.scenario_targets("a", s)
    assert {t.name for t in targets} == {
        "social/crossing order",
        "social/conflict order",
        "mission time order",
        "goal/contacts",
    }
    assert next(t for t in targets if t.name == "social/conflict order").ok is None
    assert "n/a: social/conflict order" in cm.verdict(targets)


def test_urgency_targets() -> None:
    br = {
        sc: {"best-response": summary(d_moves=d)}
        for sc, d in {"a": 0.7, "d": 0.5, "b": 0.4, "c": 0.6}.items()
    }
    t = {x.name: x.ok for x in cm.urgency_targets(br)}
    assert t == {"D share a > d": True, "D share b > c": False}


def test_tables_render_as_markdown() -> None:
    out = calibrate.render(("x", "y"), [["1", "2"]], markdown=True)
    assert out.splitlines() == ["| x | y |", "|---|---|", "| 1 | 2 |"]
    plain = calibrate.render(("x", "long"), [["1", "2"]], markdown=False)
    assert plain.splitlines()[2].startswith("1  2")


@pytest.mark.slow
def test_one_real_crossing_gives_every_figure_and_crowd_samples() -> None:
    result = calibrate.crossing(("a", "hawk", 0, True))
    f = result["figures"]
    assert f["scenario"] == "a" and f["operator"] == "hawk" and f["seed"] == 0
    assert set(cm.MEDIAN_FIGURES) <= set(f)
    assert f["d_moves"] in (None, 1.0)  # a hawk only plays D
    assert f["disagreements"] == []  # the rows say what the world counted
    samples = result["crowd_samples"]
    assert samples, "the crowd passed through no measurement area"
    areas = {s[0] for s in samples}
    assert areas <= set(calibrate.fd.BAZAAR_AREAS)
    assert all(d > 0 and v >= 0 and 0 <= slow <= 1 for _, _, d, v, slow in samples)

"""Paper-like bot operators: depend on the five informative features only, seeded, signed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sim import run_episode, scenario_config
from sim.features import FEATURE_NAMES, DecisionRequest
from sim.operators import Operator
from sim.paper_operators import (
    INFORMATIVE,
    UNINFORMATIVE,
    PaperLikeModel,
    paper_like_operator,
    paper_like_operators,
    paper_like_profile,
)

TYPICAL = {"td": 4.0, "delta_mission": 4.5, "ODC": 6.0, "RCC": 3.0, "delta_social": 1.5}


def features(**values: float) -> dict[str, float]:
    out = dict.fromkeys(FEATURE_NAMES, 2.0)
    out.update(TYPICAL)
    out.update(values)
    return out


def request(**values: float) -> DecisionRequest:
    return DecisionRequest(
        scenario="a",
        seed=0,
        decision_index=0,
        conflict_index=0,
        game_index=0,
        sim_time=1.0,
        features=features(**values),
        opponents=(3,),
        urgent=True,
    )


def test_the_informative_and_uninformative_features_are_the_papers():
    assert set(INFORMATIVE) == {"td", "delta_mission", "ODC", "RCC", "delta_social"}
    assert set(UNINFORMATIVE) == {"Nd", "RCD", "RDD", "OCD", "delta_smax"}
    assert set(INFORMATIVE) | set(UNINFORMATIVE) <= set(FEATURE_NAMES)


def test_operators_implement_the_protocol_with_distinct_names():
    family = paper_like_operators(12, seed=3)
    assert len(family) == 12
    assert all(isinstance(op, Operator) for op in family)
    assert len({op.name for op in family}) == 12
    assert {op.decide(request()) for op in family} <= {"C", "D"}


def test_profiles_are_seeded_by_seed_and_participant():
    assert paper_like_profile(4, seed=7) == paper_like_profile(4, seed=7)
    assert paper_like_profile(4, seed=7) != paper_like_profile(5, seed=7)
    assert paper_like_profile(4, seed=7) != paper_like_profile(4, seed=8)
    biases = {paper_like_profile(p, seed=0).bias for p in range(12)}
    assert len(biases) == 12  # twelve different people, not one rule twelve times


def test_decisions_replay_for_the_same_stream_and_differ_between_streams():
    def moves(stream: int) -> list[str]:
        op = paper_like_operator(2, seed=1, stream=stream)
        return [op.decide(request(td=float(k % 9))) for k in range(200)]

    assert moves(0) == moves(0)
    assert moves(0) != moves(1)


@pytest.mark.parametrize("name", [n for n in FEATURE_NAMES if n not in INFORMATIVE])
def test_other_features_do_not_change_the_choice(name: str):
    for participant in range(12):
        profile = paper_like_profile(participant, seed=0)
        base = profile.p_defect(features())
        for value in (0.0, 1.0, 50.0, 500.0):
            assert profile.p_defect(features(**{name: value})) == base


@pytest.mark.parametrize(
    ("name", "direction"),
    [("td", 1), ("delta_mission", 1), ("ODC", -1), ("RCC", 1), ("delta_social", -1)],
)
def test_each_informative_feature_pushes_every_participant_the_same_way(name: str, direction: int):
    for participant in range(12):
        profile = paper_like_profile(participant, seed=5)
        low = profile.score(features(**{name: 0.5}))
        high = profile.score(features(**{name: 20.0}))
        assert direction * (high - low) > 1.0  # logits: P(D) moves unless it saturates
        p_low, p_high = (profile.p_defect(features(**{name: v})) for v in (0.5, 20.0))
        assert direction * (p_high - p_low) >= 0.0


def test_urgent_lateness_wins_over_a_bad_conflict():
    # Two minutes late on an urgent mission (T = 20 s): M = 20 (e^6 - 1), waiting ~e^6 per s.
    stuck = features(td=120.0, delta_mission=8000.0, ODC=50.0, RCC=400.0, delta_social=50.0)
    for participant in range(12):
        profile = paper_like_profile(participant, seed=0)
        assert profile.p_defect(stuck) > 0.5
        assert profile.p_defect(features(td=0.0, delta_mission=0.0)) < profile.p_defect(stuck)


def test_lapse_bounds_the_probability_and_moves_follow_it():
    profile = paper_like_profile(0, seed=0)
    assert 0.05 <= profile.lapse <= 0.15
    extreme = [features(td=1e4, delta_mission=1e6, ODC=0.0, RCC=1e6, delta_social=0.0)]
    extreme.append(features(td=0.0, delta_mission=0.0, ODC=1e4, RCC=0.0, delta_social=1e4))
    for f in extreme:
        assert profile.lapse / 2 - 1e-12 <= profile.p_defect(f) <= 1 - profile.lapse / 2 + 1e-12
    op = paper_like_operator(0, seed=0, stream=9)
    p = profile.p_defect(features())
    games = [replace(request(), decision_index=k) for k in range(4000)]
    share = np.mean([op.decide(game) == "D" for game in games])
    assert share == pytest.approx(p, abs=0.03)


def test_model_validates_its_tables():
    with pytest.raises(ValueError, match="must name"):
        PaperLikeModel(weights=(("td", 1.0),))
    with pytest.raises(ValueError, match="lapse_range"):
        PaperLikeModel(lapse_range=(0.5, 0.2))
    with pytest.raises(ValueError, match="at least one"):
        paper_like_operators(0)


def test_a_paper_like_operator_drives_a_crossing_reproducibly():
    config = scenario_config("a", time_limit_s=40)
    runs = [run_episode(config, 11, paper_like_operator(3, seed=2, stream=11)) for _ in range(2)]
    (metrics, rows), (_, rows_again) = runs
    assert metrics["decisions"] == len(rows) > 0
    assert [r["label"] for r in rows] == [r["label"] for r in rows_again]
    assert rows == rows_again

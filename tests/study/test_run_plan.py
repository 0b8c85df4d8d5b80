"""The plan of runs, deterministic seeds, the run life cycle and the completion code."""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from study import (
    InvalidStudy,
    Run,
    abort_run,
    create_participants,
    create_study,
    current_run,
    finish_run,
    participant_runs,
    progress,
    run_plan,
    run_seed,
    start_run,
)


def test_seeds_are_deterministic_distinct_and_fit_31_bits() -> None:
    assert run_seed(1, 2, 3) == run_seed(1, 2, 3)
    seeds = {run_seed(s, p, k) for s in range(3) for p in range(20) for k in range(7)}
    assert len(seeds) == 3 * 20 * 7
    assert all(0 <= seed < 2**31 for seed in seeds)


def test_the_plan_is_practice_then_each_scenario_in_order(session: Session) -> None:
    study = create_study(
        session, name="plan", scenarios=["a", "b", "d"], runs_per_scenario=2, practice=True
    )
    [(participant, _)] = create_participants(session, study_id=study.id, n=1)
    runs = participant_runs(session, participant=participant)
    assert [(r.position, r.scenario, r.is_practice) for r in runs] == [
        (0, "a", True),
        (1, "a", False),
        (2, "a", False),
        (3, "b", False),
        (4, "b", False),
        (5, "d", False),
        (6, "d", False),
    ]
    assert [r.seed for r in runs] == [run_seed(study.id, participant.id, k) for k in range(7)]
    assert [r.seed for r in runs] == [p.seed for p in run_plan(study, participant.id)]
    assert all(r.status == "pending" and r.study_id == study.id for r in runs)
    # Asking again creates nothing new.
    assert [r.id for r in participant_runs(session, participant=participant)] == [
        r.id for r in runs
    ]
    assert session.scalar(select(func.count()).select_from(Run)) == 7


def test_no_practice_and_a_chosen_practice_scenario(session: Session) -> None:
    plain = create_study(session, name="p", scenarios=["b", "c"], practice=False)
    [(p1, _)] = create_participants(session, study_id=plain.id, n=1)
    assert [r.scenario for r in participant_runs(session, participant=p1)] == ["b", "c"]
    chosen = create_study(session, name="q", scenarios=["b"], practice_scenario="d")
    [(p2, _)] = create_participants(session, study_id=chosen.id, n=1)
    runs = participant_runs(session, participant=p2)
    assert [(r.scenario, r.is_practice) for r in runs] == [("d", True), ("b", False)]


def test_overrides_are_frozen_on_each_run(session: Session) -> None:
    study = create_study(
        session,
        name="o",
        scenarios=["a", "b"],
        crowd_overrides={
            "*": {"time_limit_s": 120},
            "b": {"crowd_size": 40},
            "practice": {"time_limit_s": 60},
        },
    )
    [(participant, _)] = create_participants(session, study_id=study.id, n=1)
    runs = participant_runs(session, participant=participant)
    assert [r.config_overrides for r in runs] == [
        {"time_limit_s": 60},
        {"time_limit_s": 120},
        {"time_limit_s": 120, "crowd_size": 40},
    ]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"name": "", "scenarios": ["a"]},
        {"name": "x", "scenarios": []},
        {"name": "x", "scenarios": ["no-such-scenario"]},
        {"name": "x", "scenarios": ["a"], "runs_per_scenario": 0},
        {"name": "x", "scenarios": ["a"], "crowd_overrides": {"z": {"crowd_size": 3}}},
        {"name": "x", "scenarios": ["a"], "crowd_overrides": {"*": {"warp": 9}}},
        {"name": "x", "scenarios": ["a"], "crowd_overrides": {"*": {"crowd_size": -1}}},
    ],
)
def test_bad_studies_are_refused(session: Session, kwargs: dict) -> None:
    with pytest.raises(InvalidStudy):
        create_study(session, **kwargs)


def test_current_run_walks_the_plan_and_the_last_finish_gives_a_code(session: Session) -> None:
    study = create_study(session, name="c", scenarios=["a", "d"], practice=True)
    [(participant, _)] = create_participants(session, study_id=study.id, n=1)
    seen = []
    while (run := current_run(session, participant=participant)) is not None:
        assert participant.completion_code is None
        assert start_run(session, run_id=run.id).status == "running"
        seen.append(run.position)
        if run.position == 1:
            abort_run(session, run_id=run.id, reason="experimenter stopped it")
        else:
            finish_run(
                session,
                run_id=run.id,
                metrics={
                    "outcome": "reached_goal",
                    "social_cost": np.float64(2.5),
                    "games_per_conflict": np.array([2, 3]),
                    "mean": float("nan"),
                },
            )
        session.refresh(participant)
    assert seen == [0, 1, 2]
    assert progress(session, participant=participant) == (3, 3)
    code = participant.completion_code
    assert code is not None and code.startswith("GW-")
    runs = participant_runs(session, participant=participant)
    assert [r.status for r in runs] == ["finished", "aborted", "finished"]
    assert runs[0].metrics == {
        "outcome": "reached_goal",
        "social_cost": 2.5,
        "games_per_conflict": [2, 3],
        "mean": None,
    }
    assert runs[0].outcome == "reached_goal" and runs[0].finished_at is not None
    # Finishing again changes nothing, the code stays.
    finish_run(session, run_id=runs[0].id, metrics={"outcome": "other"})
    session.refresh(participant)
    assert runs[0].outcome == "reached_goal" and participant.completion_code == code

"""Exported rows are exactly what was recorded, filtered, streamed in batches."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable

import pytest
from sqlalchemy.orm import Session

from sim.features import CONTEXT_COLUMNS, FEATURE_NAMES, DecisionRequest
from study import (
    EXPORT_COLUMNS,
    create_participants,
    create_study,
    decision_rows,
    participant_runs,
    record_decision,
    write_csv,
)

RequestFactory = Callable[..., DecisionRequest]


@pytest.fixture
def recorded(session: Session, make_request: RequestFactory) -> list[dict]:
    """Two studies, three participants, practice included; returns the expected rows."""
    expected: list[dict] = []
    for name, scenarios in (("one", ["a", "b"]), ("two", ["d"])):
        study = create_study(session, name=name, scenarios=scenarios, practice=True)
        for participant, _ in create_participants(
            session, study_id=study.id, n=2 if name == "one" else 1,
            external_labels=["PROLIFIC-a", None] if name == "one" else ["abc"],
        ):  # fmt: skip
            for run in participant_runs(session, participant=participant):
                for index in range(3 if run.is_practice else 4):
                    human = index % 2 == 0
                    request = make_request(
                        run,
                        index,
                        conflict_index=index // 2,
                        game_index=index % 2,
                        opponents=(7,) * (1 + index % 3),
                    )
                    move = "CD"[(index + run.id) % 2]
                    rt = 250.0 + index if human else None
                    record_decision(
                        session,
                        run_id=run.id,
                        request=request,
                        move=move,
                        decided_by="human" if human else "bot",
                        operator=None if human else "threshold",
                        reaction_time_ms=rt,
                    )
                    expected.append(
                        {
                            **request.features,
                            "label": move,
                            "study": study.id,
                            "participant": participant.id,
                            "run": run.id,
                            "scenario": run.scenario,
                            "seed": run.seed,
                            "conflict_index": index // 2,
                            "game_index": index % 2,
                            "sim_time": request.sim_time,
                            "n_opponents": 1 + index % 3,
                            "decided_by": "human" if human else "bot",
                            "reaction_time_ms": rt,
                            "operator": None if human else "threshold",
                            "participant_label": participant.external_label,
                            "_practice": run.is_practice,
                        }
                    )
    return expected


def _strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "_practice"} for row in rows]


def test_columns_are_features_label_context_operator_and_participant_label() -> None:
    expected = (*FEATURE_NAMES, "label", *CONTEXT_COLUMNS, "operator", "participant_label")
    assert expected == EXPORT_COLUMNS


@pytest.mark.parametrize("batch", [1, 3, 5000])
def test_rows_equal_what_was_recorded(session: Session, recorded: list[dict], batch: int) -> None:
    rows = list(decision_rows(session, include_practice=True, batch=batch))
    assert rows == _strip(recorded)
    assert all(list(row) == list(EXPORT_COLUMNS) for row in rows)
    assert list(decision_rows(session, batch=batch)) == _strip(
        [r for r in recorded if not r["_practice"]]
    )


def test_filters(session: Session, recorded: list[dict]) -> None:
    study_two = recorded[-1]["study"]
    participant = recorded[0]["participant"]

    def expect(**match: object) -> list[dict]:
        return _strip(
            [r for r in recorded if not r["_practice"] and all(r[k] == v for k, v in match.items())]
        )

    assert list(decision_rows(session, study_id=study_two)) == expect(study=study_two)
    assert list(decision_rows(session, scenario="b")) == expect(scenario="b")
    assert list(decision_rows(session, participant_id=participant)) == expect(
        participant=participant
    )
    assert list(decision_rows(session, decided_by="bot", batch=2)) == expect(decided_by="bot")
    assert list(decision_rows(session, study_id=study_two, scenario="a")) == []


def test_csv_reads_back_bit_for_bit(session: Session, recorded: list[dict]) -> None:
    buffer = io.StringIO()
    count = write_csv(decision_rows(session, include_practice=True, batch=4), buffer)
    assert count == len(recorded)
    buffer.seek(0)
    read = list(csv.DictReader(buffer))
    assert list(read[0]) == list(EXPORT_COLUMNS)
    for row, want in zip(read, recorded, strict=True):
        assert [float(row[n]) for n in FEATURE_NAMES] == [want[n] for n in FEATURE_NAMES]
        assert float(row["sim_time"]) == want["sim_time"]
        assert row["label"] == want["label"] and int(row["run"]) == want["run"]
        assert row["reaction_time_ms"] == (
            "" if want["reaction_time_ms"] is None else repr(want["reaction_time_ms"])
        )

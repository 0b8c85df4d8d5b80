"""Labels that a spreadsheet would run as formulas are neutralised in the text exports."""

from __future__ import annotations

import csv
import io
import json

import pyarrow.parquet as pq
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from study import decision_rows, write_csv
from study.cell_text import neutralised
from study.export_formats import stream_decisions, stream_export
from study.models import Participant
from tests.study.recorded import record_bot_study

HOSTILE = ['=HYPERLINK("http://evil.example","x")', "+1+1", "-2", "@SUM(A1)", "\tx", "\rx"]


def labelled_study(sessions: sessionmaker[Session], labels: list[str]) -> int:
    """A recorded study whose participants with decisions carry ``labels`` (cycled)."""
    study_id = record_bot_study(sessions, scenarios=("a",), participants=len(labels))
    with sessions() as session:
        played = sorted({row["participant"] for row in decision_rows(session, study_id=study_id)})
        assert len(played) >= 2, "too few participants met a pedestrian"
        people = session.scalars(select(Participant).where(Participant.id.in_(played)))
        for index, person in enumerate(people):
            person.external_label = labels[index % len(labels)]
        session.commit()
    return study_id


def test_formula_labels_get_a_quote_in_csv_jsonl_and_arff(
    sessions: sessionmaker[Session],
) -> None:
    labels = [*HOSTILE, "PANEL-7"]
    study_id = labelled_study(sessions, labels)
    with sessions() as session:
        rows = list(decision_rows(session, study_id=study_id))
    stored = {row["participant_label"] for row in rows}
    expected = {neutralised(label) for label in stored}
    assert stored & set(HOSTILE) and all(e.startswith("'") for e in expected - {"PANEL-7"})
    with sessions() as session:
        csv_bytes = b"".join(stream_decisions(session, "csv", study_id=study_id))
        jsonl = b"".join(stream_decisions(session, "jsonl", study_id=study_id)).decode()
        arff = b"".join(stream_export(rows, "arff")).decode()
        parquet = b"".join(stream_decisions(session, "parquet", study_id=study_id))
    read = list(csv.DictReader(io.StringIO(csv_bytes.decode(), newline="")))
    assert {r["participant_label"] for r in read} == expected
    assert b"".join(stream_export(rows, "csv")) == csv_bytes  # both paths neutralise
    assert {json.loads(line)["participant_label"] for line in jsonl.splitlines()} == expected
    data = arff.split("@DATA", 1)[1]
    assert not any(f",{label}" in data for label in HOSTILE)  # each behind its quote
    table = pq.read_table(io.BytesIO(parquet))  # programs read Parquet: the value as stored
    assert set(table.column("participant_label").to_pylist()) == stored
    buffer = io.StringIO()
    write_csv(rows, buffer)
    written = {r["participant_label"] for r in csv.DictReader(io.StringIO(buffer.getvalue()))}
    assert written == expected


def test_only_formula_starts_are_changed() -> None:
    assert [neutralised(v) for v in ("=1", "a=1", "", "PROLIFIC 5", "-")] == [
        "'=1", "a=1", "", "PROLIFIC 5", "'-",
    ]  # fmt: skip

"""Every export format, read back by its own ecosystem's reader, equals the stored rows.

The dataset is recorded the real way: decisions of sim World runs (scenarios c and d, bots
playing), stored with ``record_decision`` under human, bot and model deciders.
"""

from __future__ import annotations

import io
import itertools
import json
import math
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

import arff
import pandas as pd
import pyarrow.parquet as pq
import pytest
from sqlalchemy.orm import Session
from typer.testing import CliRunner

from server.cli import app
from server.settings import get_settings
from sim import World, scenario_config
from sim.features import FEATURE_NAMES, DecisionRequest
from sim.operators import bot_operator
from study import (
    EXPORT_COLUMNS,
    create_participants,
    create_study,
    decision_rows,
    export_formats,
    participant_runs,
    record_decision,
)
from study.dictionary import columns, dictionary_json, dictionary_markdown
from study.export_formats import (
    FORMATS,
    arff_header,
    parquet_schema,
    stream_decisions,
    stream_export,
    write_export,
)

GAMES_PER_RUN = 6  # enough to cover conflicts and games; each costs simulated seconds
DOCS = Path(__file__).resolve().parents[2] / "docs" / "data-dictionary.md"


@cache
def _games(scenario: str, seed: int) -> tuple[tuple[DecisionRequest, str], ...]:
    """The first games of a real crossing with a noisy best-response bot, and its moves."""
    world = World(scenario_config(scenario))
    world.reset(seed=seed)
    bot = bot_operator("noisy-best-response", seed=seed)
    games: list[tuple[DecisionRequest, str]] = []
    while len(games) < GAMES_PER_RUN and not world.done:
        event = world.advance()
        if isinstance(event, DecisionRequest):
            move = bot.decide(event)
            world.decide(move)
            games.append((event, move))
    return tuple(games)


DECIDERS = (("human", None), ("bot", "noisy-best-response"), ("model", "rf, v1 'test'"))


@pytest.fixture
def recorded(session: Session) -> list[dict[str, Any]]:
    """Two studies, three participants (one per decider), practice runs included.

    Returns the rows the export should produce, each with a ``_practice`` mark.
    """
    expected: list[dict[str, Any]] = []
    plan = (("one", ["d", "c"], True, 2), ("two", ["d"], False, 1))
    decider = itertools.cycle(DECIDERS)
    for name, scenarios, practice, n in plan:
        study = create_study(session, name=name, scenarios=scenarios, practice=practice)
        for participant, _ in create_participants(session, study_id=study.id, n=n):
            decided_by, operator = next(decider)
            for run in participant_runs(session, participant=participant):
                for k, (request, move) in enumerate(_games(run.scenario, run.seed)):
                    rt = 300.0 + 17.25 * k + run.id if decided_by == "human" else None
                    record_decision(
                        session,
                        run_id=run.id,
                        request=request,
                        move=move,
                        decided_by=decided_by,
                        operator=operator,
                        reaction_time_ms=rt,
                    )
                    expected.append(
                        {
                            **{f: request.features[f] for f in FEATURE_NAMES},
                            "label": move,
                            "study": study.id,
                            "participant": participant.id,
                            "run": run.id,
                            "scenario": run.scenario,
                            "seed": run.seed,
                            "conflict_index": request.conflict_index,
                            "game_index": request.game_index,
                            "sim_time": request.sim_time,
                            "n_opponents": request.n_opponents,
                            "decided_by": decided_by,
                            "reaction_time_ms": rt,
                            "operator": operator,
                            "participant_label": participant.external_label,
                            "_practice": run.is_practice,
                        }
                    )
    assert len(expected) > 20 and {r["conflict_index"] for r in expected} != {0}
    return expected


def _stored(rows: list[dict[str, Any]], **match: Any) -> list[dict[str, Any]]:
    return [
        {k: v for k, v in row.items() if k != "_practice"}
        for row in rows
        if not row["_practice"] and all(row[k] == v for k, v in match.items())
    ]


def _plain(value: Any) -> Any:
    """A reader's value as plain Python: NaN and pandas' missing markers become None."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if value is pd.NA:
        return None
    return value.item() if hasattr(value, "item") else value


def _records(frame: pd.DataFrame) -> list[dict[str, Any]]:
    assert list(frame.columns) == list(EXPORT_COLUMNS)
    return [
        {column: _plain(value) for column, value in zip(frame.columns, row, strict=True)}
        for row in frame.itertuples(index=False)
    ]


def read_back(data: bytes, fmt: str) -> list[dict[str, Any]]:
    """The rows as the format's own ecosystem reads them."""
    if fmt == "csv":
        frame = pd.read_csv(io.BytesIO(data))  # pandas 3 reads floats back exactly
        return _records(frame)
    if fmt == "jsonl":
        frame = pd.read_json(io.BytesIO(data), lines=True, dtype=False, precise_float=True)
        return _records(frame)
    if fmt == "parquet":
        return _records(pd.read_parquet(io.BytesIO(data)))
    decoded = arff.loads(data.decode("utf-8"))
    assert [name for name, _ in decoded["attributes"]] == list(EXPORT_COLUMNS)
    return [dict(zip(EXPORT_COLUMNS, row, strict=True)) for row in decoded["data"]]


def _same(got: list[dict[str, Any]], want: list[dict[str, Any]]) -> None:
    assert len(got) == len(want)
    for row, expected in zip(got, want, strict=True):
        for column in EXPORT_COLUMNS:  # exact: floats read back bit for bit
            assert row[column] == expected[column], (column, row[column], expected[column])
            assert type(row[column]) is type(expected[column]) or row[column] is None, column


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_format_reads_back_as_the_stored_rows(
    session: Session, recorded: list[dict[str, Any]], fmt: str
) -> None:
    stored = list(decision_rows(session))
    _same(stored, _stored(recorded))
    data = b"".join(stream_export(decision_rows(session), fmt))
    _same(read_back(data, fmt), stored)
    # The column-wise path straight from the database writes the very same bytes.
    assert b"".join(stream_decisions(session, fmt)) == data


@pytest.mark.parametrize("fmt", ["parquet", "arff"])
def test_filters_select_the_same_rows_as_decision_rows(
    session: Session, recorded: list[dict[str, Any]], fmt: str
) -> None:
    one, two = sorted({r["study"] for r in recorded})
    participant = next(r["participant"] for r in recorded if r["study"] == one)
    cases: list[tuple[dict[str, Any], dict[str, Any]]] = [
        ({"study_id": two}, {"study": two}),
        ({"scenario": "c"}, {"scenario": "c"}),
        ({"participant_id": participant}, {"participant": participant}),
        ({"decided_by": "model"}, {"decided_by": "model"}),
        ({"study_id": one, "decided_by": "bot"}, {"study": one, "decided_by": "bot"}),
    ]
    for filters, match in cases:
        want = _stored(recorded, **match)
        assert want, filters
        _same(read_back(b"".join(stream_decisions(session, fmt, **filters)), fmt), want)
    practice = [r for r in recorded if r["_practice"]]
    with_practice = read_back(b"".join(stream_decisions(session, fmt, include_practice=True)), fmt)
    assert len(with_practice) == len(recorded) and practice
    nothing = b"".join(stream_decisions(session, fmt, study_id=two, scenario="c"))
    assert read_back(nothing, fmt) == []


def _synthetic(n: int | None, operator: str | None = "bot x") -> Iterator[dict[str, Any]]:
    """Made-up rows (``n=None``: endless), for the tests that need no database."""
    for i in itertools.count() if n is None else range(n):
        row: dict[str, Any] = {name: i * 0.1 + k / 7 for k, name in enumerate(FEATURE_NAMES)}
        row["Nd"] = float(i % 5)  # integral floats stay floats
        row.update(
            label="CD"[i % 2],
            study=1,
            participant=2,
            run=3 + i // 10,
            scenario="b",
            seed=2**31 - 1,
            conflict_index=i // 4,
            game_index=i % 4,
            sim_time=1e-7 * i,
            n_opponents=1,
            decided_by="bot",
            reaction_time_ms=None,
            operator=operator,
            participant_label="PROLIFIC-1",
        )
        yield row


@pytest.mark.parametrize("fmt", FORMATS)
def test_awkward_strings_and_missing_values_survive(fmt: str) -> None:
    names = ["a,b", 'say "hi"', "it's", "50% off", "{x}", "back\\slash", "?", "tab\there", None]
    rows = [
        {**row, "operator": name} for row, name in zip(_synthetic(len(names)), names, strict=True)
    ]
    got = read_back(b"".join(stream_export(rows, fmt)), fmt)
    assert [r["operator"] for r in got] == names
    assert [r["Nd"] for r in got] == [r["Nd"] for r in rows]
    assert all(isinstance(r["Nd"], float) for r in got)
    assert [r["sim_time"] for r in got] == [r["sim_time"] for r in rows]


class _Taken:
    """An iterable that counts how many rows were taken from it."""

    def __init__(self, rows: Iterator[dict[str, Any]]) -> None:
        self._rows = rows
        self.taken = 0

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for row in self._rows:
            self.taken += 1
            yield row


@pytest.mark.parametrize("fmt", FORMATS)
def test_streaming_reads_rows_lazily_in_bounded_chunks(
    fmt: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(export_formats, "TEXT_CHUNK_ROWS", 7)
    monkeypatch.setattr(export_formats, "PARQUET_ROW_GROUP_ROWS", 21)
    endless = _Taken(_synthetic(None))
    chunks = list(itertools.islice(stream_export(endless, fmt), 4))  # would hang if eager
    assert all(chunks)
    assert endless.taken <= 4 * (21 if fmt == "parquet" else 7)
    data = b"".join(stream_export(_synthetic(100), fmt))
    if fmt == "parquet":
        assert pq.ParquetFile(io.BytesIO(data)).metadata.num_row_groups == 5  # 100 / 21
    assert len(read_back(data, fmt)) == 100


def test_an_unknown_format_fails_before_reading_a_row() -> None:
    def untouchable() -> Iterator[dict[str, Any]]:
        raise AssertionError("read a row")
        yield {}

    with pytest.raises(ValueError, match="xls"):
        stream_export(untouchable(), "xls")


@pytest.mark.parametrize("fmt", FORMATS)
def test_an_empty_export_is_readable_with_every_column(fmt: str) -> None:
    data = b"".join(stream_export([], fmt))
    if fmt == "jsonl":
        assert data == b""
        return
    if fmt == "arff":
        assert arff.loads(data.decode())["data"] == []
    elif fmt == "csv":
        assert list(pd.read_csv(io.BytesIO(data)).columns) == list(EXPORT_COLUMNS)
    else:
        assert list(pd.read_parquet(io.BytesIO(data)).columns) == list(EXPORT_COLUMNS)


def test_arff_header_declares_numeric_features_and_nominal_label_and_context() -> None:
    header = arff_header()
    assert "@ATTRIBUTE RCC NUMERIC" in header and "@ATTRIBUTE td NUMERIC" in header
    assert "@ATTRIBUTE label {C,D}" in header
    assert "@ATTRIBUTE scenario {a,b,c,d}" in header
    assert "@ATTRIBUTE decided_by {human,model,bot}" in header
    assert "@ATTRIBUTE operator STRING" in header and "@ATTRIBUTE seed INTEGER" in header
    row = next(_synthetic(1))
    with pytest.raises(ValueError, match="not declared"):
        b"".join(stream_export([{**row, "scenario": "zz"}], "arff"))


def test_write_export_counts_rows_and_writes_files(tmp_path: Path) -> None:
    path = tmp_path / "rows.parquet"
    assert write_export(_synthetic(33), "parquet", path) == 33
    assert len(pd.read_parquet(path)) == 33
    buffer = io.BytesIO()
    assert write_export(_synthetic(5), "jsonl", buffer) == 5
    assert [json.loads(line)["run"] for line in buffer.getvalue().splitlines()] == [3] * 5


def test_the_data_dictionary_covers_every_column_with_meaning_and_unit() -> None:
    dictionary = columns()
    assert tuple(c.name for c in dictionary) == EXPORT_COLUMNS
    assert all(c.meaning.strip() for c in dictionary)
    units = {c.name: c.unit for c in dictionary}
    assert units["td"] == "s" and units["sim_time"] == "s" and units["reaction_time_ms"] == "ms"
    assert all(units[f] for f in FEATURE_NAMES)
    as_json = json.loads(json.dumps(dictionary_json()))
    assert [c["name"] for c in as_json["columns"]] == list(EXPORT_COLUMNS)
    assert DOCS.read_text(encoding="utf-8") == dictionary_markdown(), (
        "docs/data-dictionary.md is stale: python -m study.dictionary > docs/data-dictionary.md"
    )
    field = parquet_schema().field("td")
    assert field.metadata[b"unit"] == b"s" and b"time delay" in field.metadata[b"meaning"]


@pytest.fixture
def cli_url(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    url = f"sqlite:///{tmp_path / 'cli.sqlite3'}"
    monkeypatch.setenv("GIVEWAY_DATABASE_URL", url)
    get_settings.cache_clear()
    yield url
    get_settings.cache_clear()


@pytest.mark.parametrize("fmt", FORMATS)
def test_giveway_export_writes_each_format(cli_url: str, tmp_path: Path, fmt: str) -> None:
    from study import make_engine, make_session_factory, upgrade

    upgrade(cli_url)
    engine = make_engine(cli_url)
    with make_session_factory(engine)() as session:
        study = create_study(session, name="cli", scenarios=["d"], practice=False)
        [(participant, _)] = create_participants(session, study_id=study.id, n=1)
        [run] = participant_runs(session, participant=participant)
        for game, move in _games(run.scenario, run.seed):
            record_decision(session, run_id=run.id, request=game, move=move, decided_by="bot")
        stored = list(decision_rows(session))
    engine.dispose()
    out = tmp_path / f"decisions.{fmt}"
    args = ["export", "--study", str(study.id), "--format", fmt, "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert f"wrote {len(stored)} decision row(s)" in result.output
    _same(read_back(out.read_bytes(), fmt), stored)

"""The decision dataset as a stream of rows (constant memory), and its CSV form.

One row per decision: the 13 features, the label, then the context columns of
``sim.features.CONTEXT_COLUMNS`` and the operator's name.  Rows come in (run, decision)
order, read in keyset-paginated batches.  Practice runs are left out unless asked for.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, TextIO

from sqlalchemy import Row, select, tuple_
from sqlalchemy.orm import Session

from sim.features import CONTEXT_COLUMNS, FEATURE_NAMES
from study.cell_text import neutralised
from study.filters import filter_decisions
from study.models import Decision, Participant, Run

EXPORT_COLUMNS: tuple[str, ...] = (
    FEATURE_NAMES + ("label",) + CONTEXT_COLUMNS + ("operator", "participant_label")
)

_SELECTED = (
    *(getattr(Decision, name) for name in FEATURE_NAMES),
    Decision.label,
    Run.study_id.label("study"),
    Run.participant_id.label("participant"),
    Decision.run_id.label("run"),
    Run.scenario,
    Run.seed,
    Decision.conflict_index,
    Decision.game_index,
    Decision.sim_time,
    Decision.n_opponents,
    Decision.decided_by,
    Decision.reaction_time_ms,
    Decision.operator,
    Participant.external_label.label("participant_label"),
    Decision.decision_index,  # the keyset cursor, not exported
)
if tuple(c.name for c in _SELECTED[:-1]) != EXPORT_COLUMNS:  # rows are zipped with the names
    raise RuntimeError("the export query's columns do not follow EXPORT_COLUMNS")


def decision_rows(
    session: Session,
    *,
    study_id: int | None = None,
    scenario: str | None = None,
    participant_id: int | None = None,
    decided_by: str | None = None,
    include_practice: bool = False,
    batch: int = 5000,
) -> Iterator[dict[str, Any]]:
    """Yield one dict per stored decision matching the filters, keys ``EXPORT_COLUMNS``."""
    pages = _pages(session, study_id, scenario, participant_id, decided_by, include_practice, batch)
    for rows in pages:
        for row in rows:
            yield dict(zip(EXPORT_COLUMNS, row, strict=False))  # drops the cursor column


def decision_columns(
    session: Session,
    *,
    study_id: int | None = None,
    scenario: str | None = None,
    participant_id: int | None = None,
    decided_by: str | None = None,
    include_practice: bool = False,
    batch: int = 10_000,
) -> Iterator[list[tuple[Any, ...]]]:
    """The rows of :func:`decision_rows`, column-wise: one list per page of up to ``batch``
    rows, holding a tuple of values per column of ``EXPORT_COLUMNS`` (for columnar writers,
    which then skip building a dict per row)."""
    pages = _pages(session, study_id, scenario, participant_id, decided_by, include_practice, batch)
    for rows in pages:
        yield list(zip(*rows, strict=True))[: len(EXPORT_COLUMNS)]


def _pages(
    session: Session,
    study_id: int | None,
    scenario: str | None,
    participant_id: int | None,
    decided_by: str | None,
    include_practice: bool,
    batch: int,
) -> Iterator[Sequence[Row[Any]]]:
    """Non-empty pages of result rows (``_SELECTED``), in (run, decision) order."""
    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    query = filter_decisions(
        select(*_SELECTED).select_from(Decision), study_id=study_id, scenario=scenario,
        participant_id=participant_id, decided_by=decided_by, include_practice=include_practice,
    ).join(Participant, Participant.id == Run.participant_id)  # fmt: skip
    query = query.order_by(Decision.run_id, Decision.decision_index).limit(batch)
    # Core execution and row values: the ORM's per-row work and an OR-shaped keyset (which
    # SQLite answers by scanning the index from the start, quadratic overall) cost 4x.
    execute = session.connection().execute
    cursor: tuple[int, int] | None = None
    while True:
        page = query
        if cursor is not None:
            page = query.where(tuple_(Decision.run_id, Decision.decision_index) > tuple_(*cursor))
        rows = execute(page).all()
        if rows:
            yield rows
        if len(rows) < batch:
            return
        cursor = (rows[-1].run, rows[-1].decision_index)


def write_csv(
    rows: Iterable[dict[str, Any]], file: TextIO, columns: Sequence[str] = EXPORT_COLUMNS
) -> int:
    """Write ``rows`` as CSV with a header line; returns the number of rows written.

    Floats are written with ``repr`` precision, so they read back bit for bit; missing
    values (a bot's reaction time) are empty cells; text that a spreadsheet would run as a
    formula gets a ``'`` in front (``study.cell_text``).
    """
    writer = csv.DictWriter(file, fieldnames=list(columns), extrasaction="ignore")
    writer.writeheader()
    count = 0
    for row in rows:
        writer.writerow({k: neutralised(v) if isinstance(v, str) else v for k, v in row.items()})
        count += 1
    return count

"""Summary figures of a study's decision dataset (the experimenters' dataset page).

Rows per scenario and per participant, the C/D balance (overall, per scenario, per
decider) and a reaction-time histogram of the humans' decisions.  The filters are those
of the export (``study.export.decision_rows``).
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy import Select, func, select
from sqlalchemy.orm import Session

from study.filters import filter_decisions
from study.models import Decision, Run

__all__ = ["dataset_stats", "reaction_time_histogram"]

RT_BINS = 30  # histogram bars
RT_QUANTILE_CAP = 0.99  # the last bar ends at this quantile; slower ones are counted apart


def _filtered(
    query: Select[Any],
    study_id: int | None,
    scenario: str | None,
    participant_id: int | None,
    decided_by: str | None,
    include_practice: bool,
) -> Select[Any]:
    return filter_decisions(
        query,
        study_id=study_id,
        scenario=scenario,
        participant_id=participant_id,
        decided_by=decided_by,
        include_practice=include_practice,
    )


def _balance(rows: list[tuple[Any, ...]]) -> dict[str, dict[str, int]]:
    """{group: {"C": n, "D": n, "rows": n}} from (group, label, count) rows."""
    out: dict[str, dict[str, int]] = {}
    for group, label, count in rows:
        entry = out.setdefault(str(group), {"C": 0, "D": 0, "rows": 0})
        entry[str(label)] = entry.get(str(label), 0) + int(count)
        entry["rows"] += int(count)
    return out


def reaction_time_histogram(values: list[float], bins: int = RT_BINS) -> dict[str, Any]:
    """Equal-width bins from 0 to the 99th percentile (at least 1 ms wide); plus summary."""
    if not values:
        return {"n": 0, "edges": [], "counts": [], "slower": 0, "median_ms": None, "mean_ms": None}
    ordered = sorted(values)
    n = len(ordered)
    top = ordered[min(n - 1, int(math.ceil(RT_QUANTILE_CAP * n)) - 1)]
    width = max(1.0, top / bins)
    counts = [0] * bins
    slower = 0
    for value in ordered:
        index = int(value // width)
        if index >= bins:
            slower += 1
        else:
            counts[index] += 1
    middle = n // 2
    median = ordered[middle] if n % 2 else (ordered[middle - 1] + ordered[middle]) / 2
    return {
        "n": n,
        "edges": [round(i * width, 3) for i in range(bins + 1)],
        "counts": counts,
        "slower": slower,
        "median_ms": median,
        "mean_ms": sum(ordered) / n,
    }


def dataset_stats(
    session: Session,
    *,
    study_id: int | None = None,
    scenario: str | None = None,
    participant_id: int | None = None,
    decided_by: str | None = None,
    include_practice: bool = False,
) -> dict[str, Any]:
    """Counts and balance of the decisions matching the filters, and the humans' RTs."""
    filters = (study_id, scenario, participant_id, decided_by, include_practice)
    label_count = (Decision.label, func.count())

    def grouped(column: Any) -> dict[str, dict[str, int]]:
        query = _filtered(select(column, *label_count), *filters).group_by(column, Decision.label)
        return _balance([tuple(row) for row in session.execute(query)])

    by_scenario = grouped(Run.scenario)
    by_participant = grouped(Run.participant_id)
    by_decider = grouped(Decision.decided_by)
    total = {"C": 0, "D": 0, "rows": 0}
    for entry in by_scenario.values():
        for key in total:
            total[key] += entry[key]
    runs = session.scalar(_filtered(select(func.count(func.distinct(Decision.run_id))), *filters))
    rt_query = _filtered(select(Decision.reaction_time_ms), *filters).where(
        Decision.reaction_time_ms.is_not(None)
    )
    rts = [float(v) for v in session.scalars(rt_query)]
    return {
        "rows": total["rows"],
        "runs": int(runs or 0),
        "balance": total,
        "by_scenario": by_scenario,
        "by_participant": by_participant,
        "by_decided_by": by_decider,
        "reaction_time": reaction_time_histogram(rts),
    }

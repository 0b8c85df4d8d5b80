"""The dataset filters shared by export, statistics and comparisons (study, scenario, …)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import ColumnElement, Select

from study.models import Decision, Run


def run_conditions(
    *, study_id: int | None, scenario: str | None, participant_id: int | None,
    include_practice: bool,
) -> list[ColumnElement[bool]]:  # fmt: skip
    """WHERE clauses on ``Run`` for the filters that are set."""
    conditions: list[ColumnElement[bool]] = []
    if study_id is not None:
        conditions.append(Run.study_id == study_id)
    if scenario is not None:
        conditions.append(Run.scenario == scenario)
    if participant_id is not None:
        conditions.append(Run.participant_id == participant_id)
    if not include_practice:
        conditions.append(Run.is_practice.is_(False))
    return conditions


def filter_decisions(
    query: Select[Any], *, study_id: int | None, scenario: str | None,
    participant_id: int | None, decided_by: str | None, include_practice: bool,
) -> Select[Any]:  # fmt: skip
    """``query`` over decisions joined to their runs, restricted by the filters."""
    query = query.join(Run, Run.id == Decision.run_id).where(
        *run_conditions(study_id=study_id, scenario=scenario, participant_id=participant_id,
                        include_practice=include_practice)
    )  # fmt: skip
    if decided_by is not None:
        query = query.where(Decision.decided_by == decided_by)
    return query

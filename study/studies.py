"""Studies: which scenarios, in which order, how many runs each, and the texts shown."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from sim import scenario_config
from study.errors import InvalidStudy, NotFound
from study.models import STUDY_STATUSES, Study
from study.panels import DEFAULT_IDLE_REMINDER_S, DEFAULT_PANEL_PARAM, checked_panel_settings

ALL_SCENARIOS = "*"  # crowd_overrides key applied to every scenario
PRACTICE = "practice"  # crowd_overrides key applied on top, to the practice run only


def scenario_overrides(study: Study, scenario: str, *, practice: bool = False) -> dict[str, Any]:
    """The ``scenario_config`` overrides for one run of ``study``.

    ``study.crowd_overrides`` maps ``"*"`` (all scenarios), a scenario id, or ``"practice"``
    to keyword overrides; later ones win in that order.
    """
    overrides = study.crowd_overrides or {}
    merged = dict(overrides.get(ALL_SCENARIOS, {}))
    merged.update(overrides.get(scenario, {}))
    if practice:
        merged.update(overrides.get(PRACTICE, {}))
    return merged


def create_study(
    session: Session,
    *,
    name: str,
    scenarios: Sequence[str],
    runs_per_scenario: int = 1,
    practice: bool = True,
    practice_scenario: str | None = None,
    instructions: str = "",
    consent_text: str = "",
    crowd_overrides: Mapping[str, Mapping[str, Any]] | None = None,
    panel_param: str = DEFAULT_PANEL_PARAM,
    completion_url: str | None = None,
    return_url: str | None = None,
    idle_reminder_s: int = DEFAULT_IDLE_REMINDER_S,
    owner_id: int | None = None,
    max_participants: int | None = None,
) -> Study:
    """Create an open study; every scenario is checked by building its world config.

    ``owner_id``: the user who owns it (study.ownership; None: admins only).
    ``max_participants``: a cap on its participants (None: none).

    Raises :class:`InvalidStudy` for an empty name or scenario list, an unknown scenario,
    ``runs_per_scenario < 1``, overrides that ``sim.scenario_config`` rejects or panel
    settings that ``study.panels.checked_panel_settings`` rejects.
    """
    name = name.strip()
    order = [s.strip() for s in scenarios if s.strip()]
    if not name:
        raise InvalidStudy("a study needs a name")
    if not order:
        raise InvalidStudy("a study needs at least one scenario")
    if runs_per_scenario < 1:
        raise InvalidStudy(f"runs_per_scenario must be >= 1, got {runs_per_scenario}")
    if max_participants is not None and max_participants < 1:
        raise InvalidStudy(f"max_participants must be >= 1, got {max_participants}")
    overrides = _checked_overrides(crowd_overrides or {}, order, practice_scenario)
    panel = checked_panel_settings(panel_param, completion_url, return_url, idle_reminder_s)
    study = Study(
        name=name,
        scenario_order=order,
        runs_per_scenario=runs_per_scenario,
        practice=practice,
        practice_scenario=practice_scenario,
        instructions=instructions,
        consent_text=consent_text,
        crowd_overrides=overrides,
        status="open",
        panel_param=panel.panel_param,
        completion_url=panel.completion_url,
        return_url=panel.return_url,
        idle_reminder_s=panel.idle_reminder_s,
        owner_id=owner_id,
        max_participants=max_participants,
    )
    for scenario in order:
        _check_config(study, scenario, practice=False)
    if practice:
        _check_config(study, practice_scenario or order[0], practice=True)
    session.add(study)
    session.commit()
    return study


def get_study(session: Session, *, study_id: int) -> Study:
    """The study with ``study_id``; :class:`NotFound` if there is none."""
    study = session.get(Study, study_id)
    if study is None:
        raise NotFound(f"no study {study_id}")
    return study


def list_studies(session: Session) -> list[Study]:
    """All studies, newest first."""
    return list(session.scalars(select(Study).order_by(Study.id.desc())))


def set_study_status(session: Session, *, study_id: int, status: str) -> Study:
    """Open or close a study; a closed study takes no new participants."""
    if status not in STUDY_STATUSES:
        raise InvalidStudy(f"status must be one of {', '.join(STUDY_STATUSES)}, got {status!r}")
    study = get_study(session, study_id=study_id)
    study.status = status
    session.commit()
    return study


def _checked_overrides(
    overrides: Mapping[str, Mapping[str, Any]], order: list[str], practice_scenario: str | None
) -> dict[str, dict[str, Any]]:
    allowed = {ALL_SCENARIOS, PRACTICE, *order}
    if practice_scenario:
        allowed.add(practice_scenario)
    checked: dict[str, dict[str, Any]] = {}
    for key, values in overrides.items():
        if key not in allowed:
            raise InvalidStudy(
                f"crowd_overrides key {key!r} is not '*', 'practice' or a scenario of the study"
            )
        if not isinstance(values, Mapping):
            raise InvalidStudy(f"crowd_overrides[{key!r}] must be a mapping of overrides")
        checked[key] = dict(values)
    try:
        json.dumps(checked)
    except (TypeError, ValueError) as exc:
        raise InvalidStudy(f"crowd_overrides must be JSON-serialisable: {exc}") from None
    return checked


def _check_config(study: Study, scenario: str, *, practice: bool) -> None:
    try:
        scenario_config(scenario, **scenario_overrides(study, scenario, practice=practice))
    except (ValueError, TypeError) as exc:
        raise InvalidStudy(f"scenario {scenario!r}: {exc}") from None

"""Editing a study after it was created (the experimenters' study page).

Runs already created keep the plan and overrides they were made with (each run froze its
``config_overrides``), so an edit never changes how a stored run replays; participants
whose runs do not exist yet get the new plan.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy.orm import Session

from study.errors import InvalidStudy
from study.models import Study
from study.panels import checked_panel_settings
from study.studies import _check_config, _checked_overrides, get_study

__all__ = ["update_study"]


def update_study(
    session: Session,
    *,
    study_id: int,
    name: str | None = None,
    scenarios: Sequence[str] | None = None,
    runs_per_scenario: int | None = None,
    practice: bool | None = None,
    practice_scenario: str | None = None,
    instructions: str | None = None,
    consent_text: str | None = None,
    crowd_overrides: Mapping[str, Mapping[str, Any]] | None = None,
    panel_param: str | None = None,
    completion_url: str | None = None,
    return_url: str | None = None,
    idle_reminder_s: int | None = None,
) -> Study:
    """Change the given fields of a study (None: unchanged), checked as ``create_study`` does.

    ``practice_scenario`` "" means "the first scenario"; ``completion_url`` and
    ``return_url`` "" mean "none".  Nothing is stored when a check
    fails (:class:`InvalidStudy`).
    """
    study = get_study(session, study_id=study_id)
    new_name = study.name if name is None else name.strip()
    order = list(study.scenario_order)
    if scenarios is not None:
        order = [s.strip() for s in scenarios if s.strip()]
    runs = study.runs_per_scenario if runs_per_scenario is None else runs_per_scenario
    has_practice = study.practice if practice is None else practice
    practice_at = study.practice_scenario
    if practice_scenario is not None:
        practice_at = practice_scenario.strip() or None
    if not new_name:
        raise InvalidStudy("a study needs a name")
    if not order:
        raise InvalidStudy("a study needs at least one scenario")
    if runs < 1:
        raise InvalidStudy(f"runs_per_scenario must be >= 1, got {runs}")
    overrides = study.crowd_overrides if crowd_overrides is None else crowd_overrides
    checked = _checked_overrides(overrides or {}, order, practice_at)
    draft = Study(
        name=new_name,
        scenario_order=order,
        runs_per_scenario=runs,
        practice=has_practice,
        practice_scenario=practice_at,
        crowd_overrides=checked,
    )
    for scenario in order:
        _check_config(draft, scenario, practice=False)
    if has_practice:
        _check_config(draft, practice_at or order[0], practice=True)
    panel = checked_panel_settings(
        study.panel_param if panel_param is None else panel_param,
        study.completion_url if completion_url is None else completion_url,
        study.return_url if return_url is None else return_url,
        study.idle_reminder_s if idle_reminder_s is None else idle_reminder_s,
    )
    study.name = new_name
    study.scenario_order = order
    study.runs_per_scenario = runs
    study.practice = has_practice
    study.practice_scenario = practice_at
    study.crowd_overrides = checked
    study.panel_param = panel.panel_param
    study.completion_url = panel.completion_url
    study.return_url = panel.return_url
    study.idle_reminder_s = panel.idle_reminder_s
    if instructions is not None:
        study.instructions = instructions
    if consent_text is not None:
        study.consent_text = consent_text
    session.commit()
    return study

"""A study's online-panel settings: checked on create and edit, kept in the database."""

from __future__ import annotations

import pytest
from sqlalchemy.orm import Session

import study
from study.errors import InvalidStudy
from study.panels import checked_panel_settings, completion_link
from study.study_edits import update_study

PROLIFIC = "https://app.prolific.com/submissions/complete?cc={code}"


def test_defaults_are_the_label_parameter_no_urls_and_a_30_s_reminder(session: Session) -> None:
    made = study.create_study(session, name="p", scenarios=["a"])
    assert (made.panel_param, made.completion_url, made.return_url, made.idle_reminder_s) == (
        "label", None, None, 30,
    )  # fmt: skip


def test_an_edit_sets_and_clears_the_panel_settings(session: Session) -> None:
    made = study.create_study(session, name="p", scenarios=["a"])
    update_study(
        session, study_id=made.id, panel_param=" PROLIFIC_PID ", completion_url=PROLIFIC,
        return_url="https://app.prolific.com/submissions/complete?cc=NOCONSENT",
        idle_reminder_s=12,
    )  # fmt: skip
    session.expire_all()
    again = study.get_study(session, study_id=made.id)
    assert again.panel_param == "PROLIFIC_PID"
    assert again.completion_url == PROLIFIC and again.idle_reminder_s == 12
    update_study(session, study_id=made.id, name="renamed")  # None: unchanged
    assert study.get_study(session, study_id=made.id).completion_url == PROLIFIC
    update_study(session, study_id=made.id, completion_url="", return_url=" ")
    session.expire_all()
    again = study.get_study(session, study_id=made.id)
    assert (again.completion_url, again.return_url) == (None, None)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"panel_param": "PROLIFIC PID"}, "panel_param"),
        ({"panel_param": ""}, "panel_param"),
        ({"panel_param": "x" * 65}, "panel_param"),
        ({"completion_url": "https://example.org/done"}, "{code} or {label}"),
        ({"completion_url": "https://e.org/{code}/{code}"}, "{code} or {label}"),
        ({"completion_url": "https://e.org/?a={label}&b={label}"}, "{code} or {label}"),
        ({"completion_url": "javascript:alert({code})"}, "http(s)"),
        ({"completion_url": "/relative?cc={code}"}, "http(s)"),
        ({"return_url": "ftp://example.org/"}, "http(s)"),
        ({"return_url": "https://e.org/a b"}, "spaces"),
        ({"return_url": "https://e.org/a\x00b"}, "control"),
        ({"return_url": "http://[::1/x"}, "http(s)"),
        ({"return_url": "https://"}, "http(s)"),
        ({"return_url": "https://e.org/" + "x" * 2000}, "2000"),
        ({"idle_reminder_s": -1}, "idle_reminder_s"),
        ({"idle_reminder_s": 3601}, "idle_reminder_s"),
    ],
)
def test_bad_settings_are_refused_and_nothing_changes(
    session: Session, settings: dict[str, object], message: str
) -> None:
    made = study.create_study(session, name="p", scenarios=["a"])
    with pytest.raises(InvalidStudy, match=message.replace("(", r"\(").replace(")", r"\)")):
        update_study(session, study_id=made.id, name="changed", **settings)  # type: ignore[arg-type]
    session.rollback()
    session.expire_all()
    again = study.get_study(session, study_id=made.id)
    assert (again.name, again.panel_param, again.completion_url) == ("p", "label", None)
    with pytest.raises(InvalidStudy):
        study.create_study(session, name="q", scenarios=["a"], **settings)  # type: ignore[arg-type]


def test_the_completion_link_fills_in_the_url_encoded_code() -> None:
    assert completion_link(PROLIFIC, "GW-AB12") == (
        "https://app.prolific.com/submissions/complete?cc=GW-AB12"
    )
    assert completion_link("https://e.org/done?c={code}&x=1", "a b&c") == (
        "https://e.org/done?c=a%20b%26c&x=1"
    )
    assert completion_link(None, "GW-1") is None and completion_link(PROLIFIC, None) is None
    sona = "https://lab.sona-systems.com/webstudy_credit.aspx?experiment_id=7&survey_code={label}"
    assert checked_panel_settings("id", sona, None, 30).completion_url == sona
    assert completion_link(sona, "GW-1", "4521") == sona.replace("{label}", "4521")
    assert checked_panel_settings("workerId", None, None, 0).idle_reminder_s == 0

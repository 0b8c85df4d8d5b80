"""A Prolific-style study from set-up to credit, in Chromium against the live server.

The experimenter sets ``panel_param`` PROLIFIC_PID, a completion URL and a return URL on
the study page and makes the open link; a participant arrives with ``?PROLIFIC_PID=abc``,
plays the (tiny) study to the end by keyboard and is sent to the completion URL with their
code; the monitor and the CSV export show ``abc``.  Another visitor declines consent and is
sent to the return URL.  The panel's own site is outside giveway: Chromium's requests to it
are answered by the test (``context.route``), which records where the browser landed.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import study
from study.accounts import create_user
from tests.browser.test_experimenter import PASSWORD, log_in

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "screenshots"
PANEL = "https://app.prolific.com/submissions/complete"
DONE = PANEL + "?cc={code}"
BACK = PANEL + "?cc=NOCONSENT"
OVERRIDES = {"*": {"crowd_size": 15, "time_limit_s": 8.0}}  # a few people, a short crossing
WAIT_MS = 60_000
OPEN_LINK_SHOWN = "() => document.getElementById('open-link-output').innerText.includes('/o/')"
SCREEN = """() => {
  const g = window.giveway;
  if (!document.getElementById("screen-complete").hidden) return "complete";
  if (!document.getElementById("screen-between").hidden) return "between";
  if (g && g.pending && g.pending.shownAt !== null && !g.pending.sent) return "prompt";
  return false;
}"""


@pytest.fixture
def database_url(tmp_path: Path) -> Iterator[str]:
    yield f"sqlite:///{tmp_path / 'giveway.sqlite3'}"


def panel_site(context: Any) -> list[str]:
    """Answers every request to the panel's site; returns the list of URLs it was asked."""
    landed: list[str] = []

    def answer(route: Any) -> None:
        landed.append(route.request.url)
        route.fulfill(status=200, content_type="text/html", body="<p>Prolific: thank you</p>")

    context.route(f"{PANEL}**", answer)
    return landed


def set_up_study(page: Any) -> tuple[int, str]:
    """On the study page: the panel settings, saved; then an open link. (id, link)."""
    page.click("#new-study")
    page.fill("#study-name", "prolific pilot")
    page.fill("#study-scenarios", "a")
    page.uncheck("#study-practice")
    page.fill("#study-overrides", '{"*": {"crowd_size": 15, "time_limit_s": 8}}')
    page.fill("#study-consent", "You agree.")
    page.click("#study-save")
    page.wait_for_selector("#make-open-link")
    study_id = int(page.url.rsplit("/", 1)[1])
    page.fill("#study-panel-param", "PROLIFIC_PID")
    page.fill("#study-completion-url", DONE)
    page.fill("#study-return-url", BACK)
    page.fill("#study-idle-reminder", "20")
    page.click("#study-save")
    page.wait_for_function("() => document.body.textContent.includes('?PROLIFIC_PID=ID')")
    page.click("#make-open-link")
    page.wait_for_function(OPEN_LINK_SHOWN)
    lines = page.inner_text("#open-link-output").split()
    assert lines[1] == f"{lines[0]}?PROLIFIC_PID=PANEL-ID"
    return study_id, lines[0]


def play_to_the_end(page: Any) -> int:
    """Answers every prompt with C or D by key; returns how many decisions were made."""
    while True:
        page.wait_for_function(SCREEN, timeout=WAIT_MS)
        screen = page.evaluate(SCREEN)
        if screen == "complete":
            return int(page.evaluate("() => window.giveway.decisions.length"))
        if screen == "between":
            page.keyboard.press("Tab")
            page.keyboard.press("Enter")
            page.wait_for_selector("#screen-run:not([hidden])")
            continue
        done = page.evaluate("() => window.giveway.decisions.length")
        page.keyboard.press("cd"[done % 2])
        page.wait_for_function(f"() => window.giveway.decisions.length > {done}", timeout=WAIT_MS)


def test_a_prolific_participant_is_sent_back_with_their_code(
    live_server: Any, browser: Any
) -> None:
    with live_server.sessions() as session:
        create_user(session, email="pat@example.org", password=PASSWORD, role="experimenter")
    admin = browser.new_context(viewport={"width": 1280, "height": 900})
    participant = browser.new_context(viewport={"width": 1366, "height": 768})
    try:
        staff = admin.new_page()
        log_in(staff, live_server.url, "pat@example.org")
        study_id, open_url = set_up_study(staff)
        stored = staff.evaluate(f"fetch('/api/studies/{study_id}').then((r) => r.json())")
        assert (stored["panel_param"], stored["completion_url"], stored["return_url"]) == (
            "PROLIFIC_PID", DONE, BACK,
        )  # fmt: skip
        assert stored["idle_reminder_s"] == 20

        landed = panel_site(participant)
        page = participant.new_page()
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"{open_url}?PROLIFIC_PID=abc&STUDY_ID=s-1&SESSION_ID=x-1")
        page.wait_for_selector("#screen-consent:not([hidden])")
        page.check("#consent-check")
        page.click("#consent-button")
        page.click("#start-button")
        decisions = play_to_the_end(page)
        code = page.inner_text("#completion-code")
        assert code.startswith("GW-")
        assert page.get_attribute("#completion-link", "href") == DONE.replace("{code}", code)
        assert page.locator("#completion-go").is_visible()
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "panel-complete.png"))
        page.wait_for_url(f"{PANEL}**", timeout=15_000)  # the automatic redirect (5 s)
        assert page.url == DONE.replace("{code}", code)
        assert landed == [page.url]
        assert errors == []

        with live_server.sessions() as session:
            [member] = study.get_study(session, study_id=study_id).participants
            assert (member.external_label, member.completion_code) == ("abc", code)

        staff.goto(f"{live_server.url}/admin#/studies/{study_id}/monitor")
        row = f"#monitor-rows tr[data-participant='{member.id}']"
        staff.wait_for_selector(f"{row}[data-state='completed']", timeout=WAIT_MS)
        assert staff.inner_text(f"{row} td:nth-child(2)") == "abc"
        staff.goto(f"{live_server.url}/admin#/studies/{study_id}/data")
        staff.wait_for_selector("#export-csv")
        with staff.expect_download() as download:
            staff.click("#export-csv")
        rows = list(csv.DictReader(io.StringIO(Path(download.value.path()).read_text())))
        assert decisions >= 1 and len(rows) == decisions
        assert {r["participant_label"] for r in rows} == {"abc"}

        declining = participant.new_page()
        declining.context.clear_cookies()
        declining.goto(f"{open_url}?PROLIFIC_PID=def")
        declining.wait_for_selector("#screen-consent:not([hidden])")
        declining.click("#decline-button")
        declining.wait_for_url(f"{PANEL}**", timeout=15_000)
        assert declining.url == BACK

        participant.clear_cookies()
        quitting = participant.new_page()
        quitting.goto(f"{open_url}?PROLIFIC_PID=ghi")
        quitting.check("#consent-check")
        quitting.click("#consent-button")
        quitting.wait_for_selector("#screen-instructions:not([hidden])")
        quitting.click("#screen-instructions .quit-button")
        quitting.wait_for_url(f"{PANEL}**", timeout=15_000)
        assert quitting.url == BACK
        assert landed[-2:] == [BACK, BACK]
    finally:
        participant.close()
        admin.close()

"""The pages run under the strict Content-Security-Policy: no violation in Chromium."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import study

pytestmark = [pytest.mark.browser]

RECORD_VIOLATIONS = """
window.__violations = [];
document.addEventListener("securitypolicyviolation",
  (e) => window.__violations.push(e.violatedDirective + " " + e.blockedURI));
"""


@pytest.fixture
def database_url(tmp_path: Path) -> Iterator[str]:
    yield f"sqlite:///{tmp_path / 'giveway.sqlite3'}"


def test_pages_and_the_participant_socket_run_under_the_policy(live_server: Any, page: Any) -> None:
    with live_server.sessions() as session:
        created = study.create_study(
            session, name="csp", scenarios=["a"], practice=False, consent_text="You agree."
        )
        [(_, token)] = study.create_participants(session, study_id=created.id, n=1)
    page.add_init_script(RECORD_VIOLATIONS)
    for path in ("/", "/login", f"/p/{token}"):
        response = page.goto(f"{live_server.url}{path}")
        assert "unsafe-inline" not in response.headers["content-security-policy"]
        page.wait_for_load_state("networkidle")
        assert page.evaluate("window.__violations") == [], path
    page.goto(f"{live_server.url}/")
    page.fill("#token-input", token)
    page.click("button[type=submit]")  # the start page's script (a file now) navigates
    page.wait_for_url(f"**/p/{token}")
    page.check("#consent-check")
    page.click("#consent-button")
    page.click("#start-button")  # the run streams over the WebSocket (connect-src 'self')
    page.wait_for_function("() => window.giveway.frames.length > 0", timeout=60_000)
    assert page.evaluate("window.__violations") == []

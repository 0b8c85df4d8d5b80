"""The study page shares a study; the colleague then sees it, a stranger does not."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import study
from study.accounts import create_user
from tests.browser.test_experimenter import PASSWORD, log_in

pytestmark = [pytest.mark.browser]


@pytest.fixture
def database_url(tmp_path: Path) -> Iterator[str]:
    yield f"sqlite:///{tmp_path / 'giveway.sqlite3'}"


def test_the_owner_shares_a_study_from_its_page(live_server: Any, browser: Any) -> None:
    with live_server.sessions() as session:
        owner = create_user(
            session, email="ann@example.org", password=PASSWORD, role="experimenter"
        )
        for email in ("bo@example.org", "cy@example.org"):
            create_user(session, email=email, password=PASSWORD, role="experimenter")
        made = study.create_study(session, name="shared pilot", scenarios=["a"], owner_id=owner.id)
    pages = {}
    for email in ("ann@example.org", "bo@example.org", "cy@example.org"):
        context = browser.new_context()
        pages[email] = context.new_page()
        log_in(pages[email], live_server.url, email)
    ann = pages["ann@example.org"]
    ann.goto(f"{live_server.url}/admin#/studies/{made.id}")
    ann.wait_for_selector("#sharing")
    assert ann.inner_text("#study-owner") == "Owner: ann@example.org"
    ann.fill("#collaborator-email", "bo@example.org")
    ann.click("#add-collaborator")
    ann.wait_for_selector("#collaborators li")
    assert ann.inner_text("#collaborators").startswith("bo@example.org")
    for email, sees in (("bo@example.org", True), ("cy@example.org", False)):
        page = pages[email]
        listed = page.evaluate("fetch('/api/studies').then((r) => r.json())")
        assert [s["name"] for s in listed["studies"]] == (["shared pilot"] if sees else [])
        page.goto(f"{live_server.url}/admin#/studies/{made.id}")
        if sees:
            page.wait_for_selector("#sharing")
            assert page.locator("#add-collaborator").count() == 0  # only the owner shares

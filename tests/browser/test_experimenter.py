"""An experimenter's walk through the pages in Chromium, against the live server.

Log in, create a study, make links, watch a bot participant (the real bot client over
HTTP and WebSocket) appear and finish in the monitor, download every export format (each
equal to ``stream_export`` of the stored rows), and replay its run game by game.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import study
from server.bot_client import BotParticipant
from sim.operators import bot_operator
from study.accounts import create_user
from study.export_formats import FORMATS, stream_export

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "screenshots"
PASSWORD = "experimenter pass 1"
WAIT_MS = 60_000
# Functions, not bare expressions: Playwright evaluates a bare string with eval(), which the
# pages' Content-Security-Policy (no 'unsafe-eval') forbids.
OPEN_LINK_SHOWN = "() => document.getElementById('open-link-output').innerText.includes('/o/')"


@pytest.fixture
def database_url(tmp_path: Path) -> Iterator[str]:
    # SQLite only: the pages do not depend on the backend, and browser tests stay short.
    yield f"sqlite:///{tmp_path / 'giveway.sqlite3'}"


def log_in(page: Any, url: str, email: str) -> None:
    page.goto(f"{url}/admin")
    page.wait_for_url("**/login**")
    page.fill("#email", email)
    page.fill("#password", PASSWORD)
    page.click("#login-button")
    page.wait_for_selector("#new-study")


def play_bot(url: str, token: str) -> threading.Thread:
    """A bot participant plays the study in the background (the real client)."""
    bot = BotParticipant(url, token, bot_operator("noisy-best-response", seed=1), speed=8.0)
    thread = threading.Thread(target=lambda: asyncio.run(bot.play()), daemon=True)
    thread.start()
    return thread


def test_an_experimenter_runs_a_study_from_the_browser(live_server: Any, page: Any) -> None:
    with live_server.sessions() as session:
        create_user(session, email="eve@example.org", password=PASSWORD, role="experimenter")
    log_in(page, live_server.url, "eve@example.org")

    page.click("#new-study")
    page.fill("#study-name", "market pilot")
    page.fill("#study-scenarios", "a")
    page.uncheck("#study-practice")
    page.fill("#study-overrides", '{"*": {"crowd_size": 25, "time_limit_s": 12}}')
    page.fill("#study-consent", "You agree.")
    page.click("#study-save")
    page.wait_for_selector("#make-links")
    study_id = int(page.url.rsplit("/", 1)[1])

    page.fill("#links-n", "2")
    page.click("#make-links")
    page.wait_for_function("() => document.getElementById('links-output').innerText.includes('/p')")
    links = page.inner_text("#links-output").split()
    assert len(links) == 2 and all(link.startswith(f"{live_server.url}/p/") for link in links)
    page.click("#make-open-link")
    page.wait_for_function(OPEN_LINK_SHOWN)

    with live_server.sessions() as session:  # a bot, as `giveway bots` makes them
        [(bot, token)] = study.create_participants(
            session, study_id=study_id, n=1, external_labels=["bot-noisy-1"], is_bot=True
        )
    page.click("#to-monitor")
    page.wait_for_selector("#monitor-rows tr")
    row = f"#monitor-rows tr[data-participant='{bot.id}']"
    assert page.locator("#monitor-rows tr").count() == 3  # two links and the bot's
    assert page.get_attribute(row, "data-state") == "not started"
    player = play_bot(live_server.url, token)
    page.wait_for_selector(
        f"{row}[data-state='playing'], {row}[data-state='deciding'], {row}[data-state='completed']",
        timeout=WAIT_MS,
    )  # it appears without a reload: the monitor polls
    page.wait_for_selector(f"{row}[data-state='completed']", timeout=WAIT_MS)
    player.join(timeout=30)
    decisions = int(page.inner_text(f"{row} .decisions"))
    assert decisions > 0
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "experimenter-monitor.png"), full_page=True)

    page.goto(f"{live_server.url}/admin#/studies/{study_id}/data")
    page.wait_for_selector("#export-csv")
    assert f"{decisions} decisions" in page.inner_text("#dataset-summary")
    assert page.locator("#dictionary tr").count() > 20
    with live_server.sessions() as session:
        rows = list(study.decision_rows(session, study_id=study_id))
    for fmt in FORMATS:
        with page.expect_download() as download:
            page.click(f"#export-{fmt}")
        saved = Path(download.value.path())
        assert saved.read_bytes() == b"".join(stream_export(rows, fmt)), fmt

    page.goto(f"{live_server.url}/admin#/studies/{study_id}/monitor")
    page.click(f"{row} .replay-link")
    page.wait_for_selector("#replay-canvas")
    assert "largest feature difference 0" in page.inner_text("#replay-check")
    moves = [r["label"] for r in rows]
    for move in moves[:3]:
        page.click("#replay-next")
        assert page.inner_text("#replay-move").startswith(move)
        assert page.locator("#payoffs td").count() == 4
    page.screenshot(path=str(ARTIFACTS / "experimenter-replay.png"), full_page=True)

"""An admin trains a model from the browser and lets it drive a study (issue 6).

A tiny train job (random forest only) on decisions recorded by bot participants runs in a
real consumer process; the admin watches its progress bar move, opens the results page
(figures from the job's report, Table 4), activates the model, puts a study in the model
condition, and a bot participant then plays a run in which the model decides every game.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import select

import study
from server.bot_client import BotParticipant
from sim.operators import bot_operator
from study.accounts import create_user
from study.models import Decision, Run
from tests.browser.conftest import LiveServer
from tests.live_server import free_port, serving
from tests.study.recorded import record_bot_study

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "screenshots"
PASSWORD = "admin workbench 1"
WAIT_MS = 180_000
# Every change of the job's progress text, as the page showed it.
WATCH_PROGRESS = """() => {
  window.progressSeen = [];
  const record = () => {
    const cell = document.querySelector("#job-rows tr .progress-value");
    const seen = window.progressSeen;
    if (cell && seen.at(-1) !== cell.textContent) seen.push(cell.textContent);
  };
  const rows = document.getElementById("job-rows");
  new MutationObserver(record).observe(rows, {childList: true, subtree: true});
  record();
}"""


@pytest.fixture
def workbench(tmp_path: Path) -> Iterator[LiveServer]:
    """The app under uvicorn plus a supervised job consumer, on SQLite."""
    from server.app import create_app
    from server.consumer import ConsumerSupervisor
    from server.settings import Settings

    port = free_port()
    settings = Settings(
        data_dir=tmp_path / "data",
        database_url=f"sqlite:///{tmp_path / 'giveway.sqlite3'}",
        port=port,
        job_heartbeat_s=0.5,
        job_progress_interval_s=0.0,
    )
    app = create_app(settings)
    with (
        serving(app, port),
        ConsumerSupervisor(settings, log_file=tmp_path / "worker.log", restart_delay_s=0.2),
    ):
        yield LiveServer(url=f"http://127.0.0.1:{port}", app=app)


def test_an_admin_trains_activates_and_deploys_a_model(workbench: LiveServer, page: Any) -> None:
    sessions = workbench.sessions
    recorded = record_bot_study(sessions, scenarios=("a", "d"), participants=2)
    with sessions() as session:
        create_user(session, email="ada@example.org", password=PASSWORD, role="admin")
        condition_study = study.create_study(
            session, name="model drives", scenarios=["a"], practice=False, runs_per_scenario=2,
            crowd_overrides={"*": {"crowd_size": 40, "time_limit_s": 20.0}},
        ).id  # fmt: skip
    page.goto(f"{workbench.url}/login")
    page.fill("#email", "ada@example.org")
    page.fill("#password", PASSWORD)
    page.click("#login-button")
    page.wait_for_selector("#new-study")

    page.click("text=Jobs")
    page.wait_for_selector("#job-form")
    page.select_option("#job-kind", "train")
    page.select_option("#job-study", str(recorded))
    page.select_option("#job-learner", "rf")
    page.fill("#job-cv-folds", "3")
    page.fill("#job-train-scenarios", "a,d")
    page.fill("#job-name", "browser rf")
    page.click("#job-start")
    page.wait_for_selector("#job-rows tr")
    page.evaluate(WATCH_PROGRESS)
    page.wait_for_selector("#job-rows tr[data-status='done']", timeout=WAIT_MS)
    seen = [int(text.rstrip(" %")) for text in page.evaluate("window.progressSeen")]
    assert seen[-1] == 100 and len(seen) >= 2 and seen == sorted(seen), seen

    page.click("#job-rows tr a")
    page.wait_for_selector("#figures img")
    page.wait_for_function(  # a function, not a bare string: the pages' CSP forbids eval
        "() => [...document.querySelectorAll('#figures img')]"
        ".every(i => i.complete && i.naturalWidth > 0)"
    )
    names = page.eval_on_selector_all("#figures img", "imgs => imgs.map(i => i.alt)")
    assert {"rf_oob.svg", "info_gain.svg", "pca_scree.svg", "confusion.svg"} <= set(names)
    assert page.locator("#table4 tbody tr").count() == 1
    page.click("button.activate")
    page.wait_for_selector("text=active")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "admin-train-results.png"), full_page=True)

    page.goto(f"{workbench.url}/admin#/studies/{condition_study}")
    page.wait_for_selector("#condition-decider")
    page.select_option("#condition-decider", "model")
    page.click("#condition-save")
    page.wait_for_function(
        "() => document.getElementById('condition-text').textContent.includes('decides by itself')"
    )

    with sessions() as session:
        [(_, token)] = study.create_participants(
            session, study_id=condition_study, n=1, external_labels=["bot-watcher-0"], is_bot=True
        )
    bot = BotParticipant(workbench.url, token, bot_operator("hawk"), speed=10.0)
    played: list[Any] = []  # Playwright's loop owns this thread: the bot gets its own
    player = threading.Thread(target=lambda: played.append(asyncio.run(bot.play())))
    player.start()
    player.join(timeout=120)
    [stats] = played
    assert stats.completion_code is not None and stats.decisions == 0  # it only watched
    with sessions() as session:
        rows = session.execute(
            select(Decision.decided_by, Decision.operator)
            .join(Run, Run.id == Decision.run_id)
            .where(Run.study_id == condition_study)
        ).all()
    assert rows and all(by == "model" and (op or "").startswith("model:rf") for by, op in rows)

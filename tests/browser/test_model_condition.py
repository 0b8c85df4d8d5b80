"""The model condition on the participant's page, in Chromium.

Without overrides the robot decides by itself: the page shows "The robot decided: …" and
never a prompt. With overrides allowed the page shows the model's suggested move and a
3-second countdown; a key press within it is stored as the participant's move
(``decided_by = "human"``), and when nobody presses the model's move is stored
(``decided_by = "model"``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sklearn.dummy import DummyClassifier
from sqlalchemy import select

import study
from learners.models import save_model
from sim.features import FEATURE_NAMES
from study.conditions import set_condition
from study.model_registry import activate_model, register_model
from study.models import Decision, Run

pytestmark = [pytest.mark.browser, pytest.mark.slow]

OVERRIDES = {"*": {"crowd_size": 25, "time_limit_s": 10.0}}  # meets people within seconds
WAIT_MS = 60_000
MODEL_MOVE = "D"  # the test model always keeps going
# Remembers whether the prompt or the banner was ever on screen, and the banner's texts.
WATCH = """() => {
  const seen = window.seen = {prompt: false, banners: []};
  const prompt = document.getElementById("prompt");
  const banner = document.getElementById("model-banner");
  const record = () => {
    if (!prompt.hidden) seen.prompt = true;
    if (!banner.hidden && seen.banners.at(-1) !== banner.textContent.trim())
      seen.banners.push(banner.textContent.trim().replace(/\\s+/g, " "));
    if (banner.hidden) seen.banners.push(null);
  };
  const observer = new MutationObserver(record);
  for (const el of [prompt, banner])
    observer.observe(el, {attributes: true, childList: true, subtree: true});
}"""
PROMPT_OR_SCREEN = """() => {
  const shown = (id) => !document.getElementById(id).hidden;
  const g = window.giveway;
  if (shown("prompt") && g.pending && g.pending.deadline !== null) return "prompt";
  if (shown("screen-between")) return "between";
  if (shown("screen-complete")) return "complete";
  return false;
}"""


def model_study(live_server: Any, tmp_path: Path, *, allow_override: bool) -> tuple[int, str]:
    """A one-run study decided by an active model that always plays ``MODEL_MOVE``."""
    estimator = DummyClassifier(strategy="constant", constant=MODEL_MOVE)
    estimator.fit(np.zeros((2, len(FEATURE_NAMES))), ["C", "D"])
    path = save_model(
        estimator, tmp_path / "model", learner="rf", metrics={}, dataset_fingerprint="0"
    )
    with live_server.sessions() as session:
        model = register_model(
            session, name="always D", learner="rf", artifact_path=path, metrics={},
            dataset_fingerprint="0",
        )  # fmt: skip
        activate_model(session, model_id=model.id)
        created = study.create_study(
            session, name="model", scenarios=["a"], practice=False,
            consent_text="I agree.", instructions="Watch the robot.", crowd_overrides=OVERRIDES,
        )  # fmt: skip
        set_condition(session, study_id=created.id, decider="model", allow_override=allow_override)
        [(_, token)] = study.create_participants(session, study_id=created.id, n=1)
    return created.id, token


def start(page: Any, url: str, token: str) -> None:
    page.goto(f"{url}/p/{token}")
    page.wait_for_selector("#screen-consent:not([hidden])")
    page.check("#consent-check")
    page.click("#consent-button")
    page.wait_for_selector("#screen-instructions:not([hidden])")
    page.evaluate(WATCH)
    page.click("#start-button")


def stored(live_server: Any, study_id: int) -> list[tuple[Any, ...]]:
    with live_server.sessions() as session:
        return [
            tuple(row)
            for row in session.execute(
                select(
                    Decision.decision_index,
                    Decision.label,
                    Decision.decided_by,
                    Decision.operator,
                    Decision.reaction_time_ms,
                )
                .join(Run, Run.id == Decision.run_id)
                .where(Run.study_id == study_id)
                .order_by(Decision.decision_index)
            ).all()  # fmt: skip
        ]


def test_the_robot_decides_by_itself_and_no_prompt_is_shown(
    live_server: Any, page: Any, tmp_path: Path
) -> None:
    study_id, token = model_study(live_server, tmp_path, allow_override=False)
    start(page, live_server.url, token)
    page.wait_for_selector("#model-banner:not([hidden])", timeout=WAIT_MS)
    assert page.inner_text("#model-banner") == "The robot decided: keep going (D)"
    assert page.is_hidden("#prompt")
    page.wait_for_selector("#screen-complete:not([hidden])", timeout=WAIT_MS)

    seen = page.evaluate("() => window.seen")
    watched = page.evaluate(
        "() => ({decisions: giveway.decisions, modelDecisions: giveway.modelDecisions})"
    )
    assert not seen["prompt"], "a prompt was shown in the model condition"
    assert watched["decisions"] == []
    assert "The robot decided: keep going (D)" in seen["banners"]
    rows = stored(live_server, study_id)
    assert rows and [r[0] for r in rows] == [d["decision_index"] for d in watched["modelDecisions"]]
    assert all(
        label == MODEL_MOVE and by == "model" and (op or "").startswith("model:rf") and rt is None
        for _, label, by, op, rt in rows
    ), rows


def test_with_overrides_a_key_press_in_the_window_wins(
    live_server: Any, page: Any, tmp_path: Path
) -> None:
    study_id, token = model_study(live_server, tmp_path, allow_override=True)
    start(page, live_server.url, token)
    pressed: list[int] = []  # games the participant overrode (the first); the rest watched
    watched: list[int] = []
    while True:
        page.wait_for_function(PROMPT_OR_SCREEN, timeout=WAIT_MS)
        screen = page.evaluate(PROMPT_OR_SCREEN)
        if screen == "complete":
            break
        assert screen == "prompt", screen
        index = page.evaluate("() => window.giveway.pending.decision_index")
        assert page.is_visible("#override") and page.is_visible("#countdown")
        assert page.inner_text("#override-move") == "keep going (D)"
        first = float(page.inner_text("#countdown"))
        assert 2.0 < first <= 3.0, first
        if not pressed:
            page.wait_for_timeout(400)
            assert float(page.inner_text("#countdown")) < first  # it counts down
            page.keyboard.press("c")  # override the model's D
            page.wait_for_function("() => window.giveway.decisions.length === 1", timeout=WAIT_MS)
            pressed.append(index)
            continue
        page.wait_for_selector("#model-banner:not([hidden])", timeout=WAIT_MS)
        assert page.inner_text("#model-banner") == "The robot decided: keep going (D)"
        watched.append(index)
    assert pressed and watched, "the run needs at least two games"

    decisions = page.evaluate("() => window.giveway.decisions")
    assert [(d["decision_index"], d["move"]) for d in decisions] == [(pressed[0], "C")]
    models = page.evaluate("() => window.giveway.modelDecisions")
    assert [(d["decision_index"], d["move"]) for d in models] == [(i, "D") for i in watched]
    rows = {r[0]: r[1:] for r in stored(live_server, study_id)}
    assert sorted(rows) == sorted(pressed + watched)
    label, by, operator, reaction = rows[pressed[0]]
    assert (label, by, operator) == ("C", "human", None)
    assert reaction is not None and 300 <= reaction < 3000
    assert reaction == decisions[0]["reaction_time_ms"]
    for index in watched:
        label, by, operator, reaction = rows[index]
        assert (label, by, reaction) == ("D", "model", None)
        assert (operator or "").startswith("model:rf")

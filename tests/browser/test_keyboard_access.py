"""Keyboard alone, from consent to the first decision, with visible focus, accessible names,
WCAG AA contrast of every text as Chromium renders it, and a console free of errors.

No mouse event is sent: Tab, Space and Enter reach and press the controls, the D key
answers the first prompt.  At each screen every visible text's colour is composited over
the backgrounds behind it and its contrast ratio measured (4.5:1, or 3:1 for large text).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import study
from tests.static.colour_science import RGB, contrast_ratio, over, parse_colour

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "screenshots"
OVERRIDES = {"*": {"crowd_size": 25, "time_limit_s": 10.0}}
WAIT_MS = 60_000
ACTIVE = "() => document.activeElement && document.activeElement.id"
FOCUS_RING = """() => {
  const style = getComputedStyle(document.activeElement);
  return {style: style.outlineStyle, width: parseFloat(style.outlineWidth)};
}"""
# Each visible element with text of its own: its colour, size, weight and the background
# colours from it up to the root (composited in Python).
TEXTS = """() => {
  const out = [];
  for (const el of document.querySelectorAll("body *")) {
    const own = Array.from(el.childNodes).some((n) => n.nodeType === 3 && n.textContent.trim());
    if (!own || !el.checkVisibility() || el.closest(".visually-hidden")) continue;
    const style = getComputedStyle(el);
    const backs = [];
    for (let up = el; up; up = up.parentElement) backs.push(getComputedStyle(up).backgroundColor);
    out.push({tag: el.tagName.toLowerCase(), id: el.id, text: el.textContent.trim().slice(0, 30),
      color: style.color, size: parseFloat(style.fontSize), weight: Number(style.fontWeight),
      backs});
  }
  return out;
}"""


@pytest.fixture
def database_url(tmp_path: Path) -> Iterator[str]:
    yield f"sqlite:///{tmp_path / 'giveway.sqlite3'}"


def background(layers: list[str]) -> RGB:
    """The colour behind an element: its ancestors' backgrounds painted over white."""
    colour: RGB = (255.0, 255.0, 255.0)
    for layer in reversed(layers):
        rgb, alpha = parse_colour(layer)
        colour = over(rgb, alpha, colour)
    return colour


def low_contrast(page: Any, at_least: int) -> list[tuple[str, str, float]]:
    """Texts below WCAG AA on the screen shown (after checking ``at_least`` were measured)."""
    found = []
    texts = page.evaluate(TEXTS)
    assert len(texts) >= at_least, texts
    for text in texts:
        back = background(text["backs"])
        rgb, alpha = parse_colour(text["color"])
        ratio = contrast_ratio(over(rgb, alpha, back), back)
        large = text["size"] >= 24 or (text["size"] >= 18.66 and text["weight"] >= 700)
        if ratio < (3.0 if large else 4.5):
            found.append((text["tag"] + "#" + text["id"], text["text"], round(ratio, 2)))
    return found


def tab_to(page: Any, element_id: str, limit: int = 6) -> None:
    """Tab until ``element_id`` has the focus (at most ``limit`` presses) and check its ring."""
    for _ in range(limit):
        page.keyboard.press("Tab")
        if page.evaluate(ACTIVE) == element_id:
            ring = page.evaluate(FOCUS_RING)
            assert ring["style"] != "none" and ring["width"] >= 2, (element_id, ring)
            return
    raise AssertionError(f"{element_id} not reached by Tab; focus on {page.evaluate(ACTIVE)}")


def test_consent_to_the_first_decision_by_keyboard(live_server: Any, page: Any) -> None:
    with live_server.sessions() as session:
        made = study.create_study(session, name="keys", scenarios=["a"], practice=True,
                                  consent_text="You agree.", crowd_overrides=OVERRIDES)  # fmt: skip
        [(_, token)] = study.create_participants(session, study_id=made.id, n=1)
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on(
        "response", lambda r: problems.append(f"{r.status} {r.url}") if r.status >= 400 else None
    )
    page.goto(f"{live_server.url}/p/{token}")
    page.wait_for_selector("#screen-consent:not([hidden])")
    assert low_contrast(page, at_least=5) == []
    assert page.get_by_role("checkbox", name=re.compile("agree to take part")).count() == 1

    tab_to(page, "consent-check")
    page.keyboard.press("Space")
    assert page.is_checked("#consent-check") and page.is_enabled("#consent-button")
    tab_to(page, "consent-button")
    page.keyboard.press("Enter")
    page.wait_for_selector("#screen-instructions:not([hidden])")
    assert low_contrast(page, at_least=8) == []
    tab_to(page, "start-button")
    page.keyboard.press("Space")

    page.wait_for_function(
        "() => window.giveway.pending && window.giveway.pending.shownAt !== null", timeout=WAIT_MS
    )
    assert page.evaluate(ACTIVE) == "prompt"  # the prompt takes the focus when it appears
    assert page.get_by_role("group", name="Give way (C) or keep going (D)?").count() == 1
    assert page.get_by_role("button", name="Give way (C)").count() == 1
    assert page.get_by_role("button", name="Keep going (D)").count() == 1
    assert page.get_by_role("img", name=re.compile("^The market: the robot")).count() == 1
    assert "Decision" in page.inner_text("#announce")  # said by screen readers (aria-live)
    assert low_contrast(page, at_least=4) == []
    tab_to(page, "choice-c", limit=1)  # the first control after the prompt
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "keyboard-focus.png"))
    page.keyboard.press("d")  # the shortcut answers whatever has the focus
    page.wait_for_function("() => window.giveway.decisions.length === 1", timeout=WAIT_MS)
    assert page.evaluate("() => window.giveway.decisions[0].move") == "D"
    assert problems == []  # no console error, no failed request (the favicon included)

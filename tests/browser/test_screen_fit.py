"""The run screen fits the viewport at five common sizes, with the prompt clear of the map.

At each size a participant plays until the first decision prompt (and its idle reminder);
then the prompt's two buttons must lie wholly inside the viewport and must not intersect
where the renderer drew the robot or any opponent of the conflict (``drawnBoxes()``), the
page must not scroll, and the canvas must use most of the limiting dimension.  A
screenshot per size is kept in ``artifacts/screenshots/fit-<w>x<h>.png``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import study

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "screenshots"
OVERRIDES = {"*": {"crowd_size": 25, "time_limit_s": 10.0}}  # meets people within seconds
WAIT_MS = 60_000
# (width, height, device pixel ratio, touch, where the dock goes)
VIEWPORTS = [
    (1280, 720, 1, False, "beside"),
    (1366, 768, 1, False, "beside"),
    (1920, 1080, 1, False, "beside"),
    (390, 844, 3, True, "below"),
    (844, 390, 3, True, "beside"),
]
PROMPT_READY = """() => {
  const g = window.giveway;
  return !document.getElementById("prompt").hidden && g.pending && g.pending.shownAt !== null;
}"""
PAGE_BOX = """() => ({
  scrollW: document.documentElement.scrollWidth, scrollH: document.documentElement.scrollHeight,
  innerW: window.innerWidth, innerH: window.innerHeight,
})"""


@pytest.fixture
def database_url(tmp_path: Path) -> Iterator[str]:
    yield f"sqlite:///{tmp_path / 'giveway.sqlite3'}"  # the layout does not depend on it


def overlaps(a: dict[str, float], b: dict[str, float]) -> bool:
    across = a["left"] < b["right"] and b["left"] < a["right"]
    return across and a["top"] < b["bottom"] and b["top"] < a["bottom"]


def as_edges(box: dict[str, float]) -> dict[str, float]:
    """Playwright's {x, y, width, height} as {left, top, right, bottom}."""
    return {"left": box["x"], "top": box["y"], "right": box["x"] + box["width"],
            "bottom": box["y"] + box["height"]}  # fmt: skip


def check_fit(page: Any, width: int, height: int) -> dict[str, Any]:
    """Asserts the fit; returns the measured boxes (for the failure message and the note)."""
    drawn = page.evaluate("() => window.giveway.drawnBoxes()")
    ids = {b["id"] for b in drawn}
    assert "robot" in ids and "principal" in ids, drawn  # a conflict is on screen
    size = page.evaluate(PAGE_BOX)
    assert size["scrollW"] <= width and size["scrollH"] <= height, size  # nothing scrolls
    measured: dict[str, Any] = {"drawn": drawn}
    for selector in ("#choice-c", "#choice-d", "#prompt"):
        box = page.locator(selector).bounding_box()
        assert box is not None, selector
        edges = as_edges(box)
        measured[selector] = edges
        inside = (edges["left"] >= 0 and edges["top"] >= 0 and edges["right"] <= width
                  and edges["bottom"] <= height)  # fmt: skip
        assert inside, (selector, edges, (width, height))
        hits = [b for b in drawn if overlaps(edges, b)]
        assert hits == [], (selector, edges, hits)
    canvas = page.locator("#market").bounding_box()
    assert canvas is not None
    measured["canvas"] = as_edges(canvas)
    assert max(canvas["width"] / width, canvas["height"] / height) >= 0.75, canvas
    assert canvas["y"] + canvas["height"] <= height and canvas["x"] + canvas["width"] <= width
    for shape in drawn:  # the boxes are where the canvas is on screen (any pixel ratio)
        middle = ((shape["left"] + shape["right"]) / 2, (shape["top"] + shape["bottom"]) / 2)
        assert canvas["x"] <= middle[0] <= canvas["x"] + canvas["width"], (shape, canvas)
        assert canvas["y"] <= middle[1] <= canvas["y"] + canvas["height"], (shape, canvas)
    ratio = page.evaluate("() => window.giveway.renderer.pixelRatio")
    assert page.evaluate("() => document.getElementById('market').width") == round(
        canvas["width"] * ratio
    )
    return measured


@pytest.mark.parametrize(("width", "height", "ratio", "touch", "dock"), VIEWPORTS)
def test_the_prompt_fits_beside_or_below_the_map(
    live_server: Any, browser: Any, width: int, height: int, ratio: int, touch: bool, dock: str
) -> None:
    with live_server.sessions() as session:
        made = study.create_study(session, name="fit", scenarios=["a"], practice=False,
                                  consent_text="You agree.", crowd_overrides=OVERRIDES,
                                  idle_reminder_s=1)  # fmt: skip
        [(_, token)] = study.create_participants(session, study_id=made.id, n=1)
    context = browser.new_context(
        viewport={"width": width, "height": height}, device_scale_factor=ratio, has_touch=touch
    )
    try:
        page = context.new_page()
        page.goto(f"{live_server.url}/p/{token}")
        page.check("#consent-check")
        page.click("#consent-button")
        page.click("#start-button")
        page.wait_for_function(PROMPT_READY, timeout=WAIT_MS)
        assert page.get_attribute("#stage", "data-layout") == dock
        check_fit(page, width, height)
        page.wait_for_selector("#reminder:not([hidden])", timeout=5_000)  # idle_reminder_s=1
        check_fit(page, width, height)  # the reminder pushes nothing out of view
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / f"fit-{width}x{height}.png"))
        page.keyboard.press("c")
        page.wait_for_function("() => window.giveway.decisions.length === 1", timeout=WAIT_MS)
        assert page.locator("#reminder").is_hidden()
    finally:
        context.close()

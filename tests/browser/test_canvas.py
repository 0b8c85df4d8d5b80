"""The canvas draws a hand-built snapshot: zones turn with their agent, cones, highlights."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.browser

STATIC = Path(__file__).resolve().parents[2] / "static"
ORIGIN = "http://giveway.test"

ZONES = {"personal": 0.46, "social": 1.22, "rear_factor": 1.5}
MAP = {
    "name": "test",
    "width": 20.0,
    "height": 15.0,
    "walls": [[[0, 0], [20, 0]], [[20, 0], [20, 15]], [[20, 15], [0, 15]], [[0, 15], [0, 0]]],
    "stalls": [[[14, 11], [18, 11], [18, 13], [14, 13]]],
    "shops": [{"name": "spices", "x": 15.0, "y": 10.5}],
    "gates": [[0.5, 7.5]],
    "robot_start": [1.0, 7.0],
    "robot_goal": [19.0, 7.0],
}
SNAPSHOT = {
    "t": 12.3,
    "step": 369,
    "done": False,
    "robot": {
        "id": -1,
        "x": 5.0,
        "y": 7.0,
        "heading": 0.0,
        "vx": 1.0,
        "vy": 0.0,
        "length": 0.91,
        "width": 0.5,
        "path": [[5.0, 7.0], [7.0, 6.0], [19.0, 6.0]],
        "zones": {**ZONES, "cone": {"radius": 3.0, "half_angle": 0.5236}},
    },
    "pedestrians": [
        {
            "id": 4,
            "x": 9.0,
            "y": 7.0,
            "heading": math.pi,
            "vx": -1.2,
            "vy": 0.0,
            "radius": 0.25,
            "dwelling": False,
            "zones": {**ZONES, "cone": {"radius": 3.6, "half_angle": 0.5236}},
        },
        {
            "id": 9,
            "x": 4.0,
            "y": 2.0,
            "heading": 0.0,
            "vx": 0.0,
            "vy": 0.0,
            "radius": 0.25,
            "dwelling": True,
            "zones": {**ZONES, "cone": None},
        },
    ],
    "conflict": {"index": 2, "game": 1, "opponents": [4], "principal": 4},
    "pending": True,
    "mission": {"urgent": True, "clock_s": 12.3, "delay_s": 2.1, "cost": 2.3, "time_limit_s": 240},
    "costs": {"social": 14.0, "mission": 2.3, "contacts": 0},
}

PAGE = """<!doctype html><html><body style="margin:0">
<canvas id="market" width="1000" height="750"></canvas>
<script type="module">
import { MarketRenderer } from "/static/js/canvas.js";
const renderer = new MarketRenderer(document.getElementById("market"));
renderer.setMap(%s);
renderer.draw(%s);
window.pixelAt = (x, y) => {
  const [cx, cy] = renderer.toCanvas(x, y);
  const data = renderer.ctx.getImageData(Math.round(cx), Math.round(cy), 1, 1).data;
  return Array.from(data);
};
window.ringPixels = (x, y, radiusPx) => {
  const [cx, cy] = renderer.toCanvas(x, y);
  const out = [];
  for (let k = 0; k < 16; k++) {
    const a = (2 * Math.PI * k) / 16;
    const px = Math.round(cx + radiusPx * Math.cos(a));
    const py = Math.round(cy + radiusPx * Math.sin(a));
    out.push(Array.from(renderer.ctx.getImageData(px, py, 1, 1).data));
  }
  return out;
};
window.ready = true;
</script></body></html>"""


def serve_static(route: Any) -> None:
    path = route.request.url.removeprefix(ORIGIN)
    if path == "/canvas":
        route.fulfill(
            status=200,
            content_type="text/html",
            body=PAGE % (json.dumps(MAP), json.dumps(SNAPSHOT)),
        )
        return
    file = STATIC / path.removeprefix("/static/")
    if path.startswith("/static/") and file.is_file():
        route.fulfill(status=200, content_type="text/javascript", body=file.read_text())
    else:
        route.fulfill(status=404, body="")


def is_cone(rgba: list[int]) -> bool:
    r, _, b, _ = rgba
    return b > r + 40 and b > 180


def is_personal(rgba: list[int]) -> bool:
    r, _, b, _ = rgba
    return r > b + 100


def is_social_only(rgba: list[int]) -> bool:
    r, _, b, _ = rgba
    return 20 < r - b <= 100


def is_floor(rgba: list[int]) -> bool:
    return all(abs(c - 228) <= 2 for c in rgba[:3])


@pytest.fixture
def drawn(page: Any) -> Any:
    page.route(f"{ORIGIN}/**", serve_static)
    page.goto(f"{ORIGIN}/canvas")
    page.wait_for_function("window.ready === true")
    return page


def pixel(page: Any, x: float, y: float) -> list[int]:
    return list(page.evaluate("([x, y]) => window.pixelAt(x, y)", [x, y]))


def test_movement_cone_is_drawn_ahead_of_a_moving_robot(drawn: Any) -> None:
    # 2.2 m ahead, 20 degrees off the axis: inside the 30-degree cone, outside every zone
    angle = math.radians(20)
    assert is_cone(pixel(drawn, 5 + 2.2 * math.cos(angle), 7 + 2.2 * math.sin(angle)))
    # 40 degrees off the axis is outside the cone
    angle = math.radians(40)
    assert is_floor(pixel(drawn, 5 + 2.2 * math.cos(angle), 7 + 2.2 * math.sin(angle)))


def test_personal_space_reaches_further_ahead_and_sideways_than_behind(drawn: Any) -> None:
    # the pedestrian at (9, 7) faces -x; its body radius is 0.25 m
    assert is_personal(pixel(drawn, 9.0, 7.0 + 0.6))  # beside: 0.25 + 0.46 = 0.71 m
    assert is_social_only(pixel(drawn, 9.0 + 0.6, 7.0))  # behind: personal reaches 0.56 m
    assert is_social_only(pixel(drawn, 9.0, 7.0 + 1.3))  # beside: social reaches 1.47 m
    assert is_floor(pixel(drawn, 9.0 + 1.2, 7.0))  # behind: social reaches 0.25 + 1.22/1.5
    # the robot's spaces turn with it too: it faces +x, 0.455 m half-length
    assert is_social_only(pixel(drawn, 5.0 - 0.455 - 0.6, 7.0))
    assert is_personal(pixel(drawn, 5.0, 7.0 + 0.25 + 0.3))


def test_no_cone_for_a_standing_pedestrian(drawn: Any) -> None:
    for dx in (1.0, 2.0, 2.8):
        assert not is_cone(pixel(drawn, 4.0 + dx, 2.0))


def test_robot_box_path_and_conflict_highlight(drawn: Any) -> None:
    r, g, b, _ = pixel(drawn, 5.0 - 0.3, 7.0)  # the box, behind its white nose
    assert g > r + 50 and g > b + 50
    on_path = [pixel(drawn, 12.0 + 0.1 * k, 6.0) for k in range(10)]  # a dashed line
    assert sum(g > r + 40 and g > b + 40 for r, g, b, _ in on_path) >= 4
    scale = 47.0  # px per metre for a 20 m x 15 m map on a 1000 x 750 canvas, 8 px margins
    ring = drawn.evaluate("([x, y, r]) => window.ringPixels(x, y, r)", [9.0, 7.0, 0.25 * scale + 4])
    red = [p for p in ring if p[0] > 180 and p[1] < 90 and p[2] < 90]
    assert len(red) >= 8, ring

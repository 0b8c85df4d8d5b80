"""SVG rendering of maps and frames: well-formed, complete, and geometrically right."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from typing import Any

import pytest

from sim.market import load_map
from sim.render_svg import render_map_svg, render_svg, robot_corners

SVG = "{http://www.w3.org/2000/svg}"
HEIGHT = 8.0


def _geometry() -> dict[str, Any]:
    return {
        "name": "test hall",
        "width": 12.0,
        "height": HEIGHT,
        "walls": [[[0, 0], [12, 0]], [[12, 0], [12, 8]], [[12, 8], [0, 8]], [[0, 8], [0, 5]]],
        "stalls": [[[4, 5], [8, 5], [8, 7], [4, 7]], [[9, 1], [11, 1], [10, 2.5]]],
        "shops": [{"name": "Spices & <Tea>", "x": 6.0, "y": 4.4}],
        "gates": [[0, 2.5]],
        "robot_start": [1, 2.5],
        "robot_goal": [11, 4],
    }


def _zones(cone: dict[str, float] | None) -> dict[str, Any]:
    return {"personal": 0.46, "social": 1.22, "rear_factor": 1.5, "cone": cone}


HEADING = math.radians(30.0)


def _snapshot() -> dict[str, Any]:
    return {
        "t": 12.3,
        "step": 369,
        "done": False,
        "robot": {
            "id": -1,
            "x": 5.0,
            "y": 3.0,
            "heading": HEADING,
            "vx": math.cos(HEADING),
            "vy": math.sin(HEADING),
            "length": 0.91,
            "width": 0.5,
            "path": [[5.0, 3.0], [7.0, 3.5], [9.0, 3.8], [11.0, 4.0]],
            "zones": _zones({"radius": 3.0, "half_angle": 0.5236}),
        },
        "pedestrians": [
            {
                "id": 4,
                "x": 7.0,
                "y": 3.2,
                "heading": math.pi,
                "vx": -1.2,
                "vy": 0.0,
                "radius": 0.25,
                "dwelling": False,
                "zones": _zones({"radius": 3.6, "half_angle": 0.5236}),
            },
            {
                "id": 9,
                "x": 6.0,
                "y": 1.5,
                "heading": 1.2,
                "vx": 0.3,
                "vy": 1.1,
                "radius": 0.25,
                "dwelling": False,
                "zones": _zones({"radius": 3.4, "half_angle": 0.5236}),
            },
            {
                "id": 12,
                "x": 6.0,
                "y": 4.4,
                "heading": 1.57,
                "vx": 0.0,
                "vy": 0.0,
                "radius": 0.25,
                "dwelling": True,
                "zones": _zones(None),
            },
        ],
        "conflict": {"index": 2, "game": 1, "opponents": [4, 9], "principal": 4},
        "pending": True,
        "mission": {
            "urgent": True,
            "clock_s": 12.3,
            "delay_s": 2.1,
            "cost": 2.3,
            "time_limit_s": 240,
        },
        "costs": {"social": 14.0, "mission": 2.3, "contacts": 0},
    }


def _parse(svg: str) -> ET.Element:
    return ET.fromstring(svg.split("?>", 1)[1] if svg.startswith("<?xml") else svg)


def _by_class(root: ET.Element, tag: str, cls: str) -> list[ET.Element]:
    return [e for e in root.iter(SVG + tag) if cls in (e.get("class") or "").split()]


def _points(attr: str) -> list[tuple[float, float]]:
    return [(float(a), float(b)) for a, b in (p.split(",") for p in attr.split())]


def _numbers(text: str) -> list[float]:
    return [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", text)]


def test_frame_parses_and_has_one_circle_per_pedestrian() -> None:
    svg = render_svg(_geometry(), _snapshot())
    root = _parse(svg)
    assert root.tag == SVG + "svg"
    bodies = _by_class(root, "circle", "pedestrian")
    assert [b.get("id") for b in bodies] == ["ped-4", "ped-9", "ped-12"]
    for body, ped in zip(bodies, _snapshot()["pedestrians"], strict=True):
        assert float(body.get("cx", "nan")) == pytest.approx(ped["x"], abs=1e-3)
        assert float(body.get("cy", "nan")) == pytest.approx(HEIGHT - ped["y"], abs=1e-3)
        assert float(body.get("r", "nan")) == pytest.approx(0.25)
    # the map is there too, and the shop name was escaped
    assert len(_by_class(root, "polygon", "stall")) == 2
    assert len(_by_class(root, "circle", "entrance")) == 1
    assert len(_by_class(root, "line", "wall")) == 4
    texts = [t.text or "" for t in root.iter(SVG + "text")]
    assert "Spices & <Tea>" in texts


def test_one_cone_per_moving_agent_along_its_velocity() -> None:
    snapshot = _snapshot()
    root = _parse(render_svg(_geometry(), snapshot))
    cones = _by_class(root, "path", "cone")
    assert sorted(c.get("data-agent") or "" for c in cones) == ["ped-4", "ped-9", "robot"]
    ped4 = next(c for c in cones if c.get("data-agent") == "ped-4")
    numbers = _numbers(ped4.get("d", ""))
    apex, first = numbers[0:2], numbers[2:4]
    assert apex == pytest.approx([7.0, HEIGHT - 3.2], abs=1e-3)
    # ped 4 walks west (velocity angle pi): first edge at pi - 30 degrees, radius 3.6
    angle = math.pi - 0.5236
    expected = [7.0 + 3.6 * math.cos(angle), HEIGHT - (3.2 + 3.6 * math.sin(angle))]
    assert first == pytest.approx(expected, abs=1e-3)
    # a circular arc of the cone's radius follows
    assert "A3.6,3.6" in (ped4.get("d") or "")


def test_zones_are_oriented_eggs() -> None:
    root = _parse(render_svg(_geometry(), _snapshot()))
    personal = _by_class(root, "path", "personal")
    social = _by_class(root, "path", "social")
    assert len(personal) == 4 and len(social) == 4  # 3 pedestrians + the robot
    ped4 = personal[0].get("d") or ""
    # front half-ellipse reaches radius + r_p, the rear one radius + r_p / rear_factor
    assert f"A{0.25 + 0.46:.2f},{0.25 + 0.46:.2f}" in ped4
    assert f"A{0.25 + 0.46 / 1.5:.3f},{0.25 + 0.46:.2f}" in ped4
    assert "rotate(-180)" in (personal[0].get("transform") or "")


def test_principal_opponent_is_highlighted_more_strongly() -> None:
    root = _parse(render_svg(_geometry(), _snapshot()))
    rings = _by_class(root, "circle", "opponent")
    assert sorted(r.get("data-id") or "" for r in rings) == ["4", "9"]
    principal = _by_class(root, "circle", "principal")
    assert [p.get("data-id") for p in principal] == ["4"]
    other = next(r for r in rings if r.get("data-id") == "9")
    assert float(principal[0].get("stroke-width", "0")) > float(other.get("stroke-width", "0"))
    assert float(principal[0].get("cx", "nan")) == pytest.approx(7.0)


def test_robot_box_corners_are_rotated() -> None:
    snapshot = _snapshot()
    root = _parse(render_svg(_geometry(), snapshot))
    (robot,) = _by_class(root, "polygon", "robot")
    drawn = _points(robot.get("points", ""))
    c, s = math.cos(HEADING), math.sin(HEADING)
    hl, hw = 0.91 / 2, 0.5 / 2
    expected = []
    for u, v in [(hl, hw), (hl, -hw), (-hl, -hw), (-hl, hw)]:
        expected.append((5.0 + c * u - s * v, HEIGHT - (3.0 + s * u + c * v)))
    assert len(drawn) == 4
    for (dx, dy), (ex, ey) in zip(drawn, expected, strict=True):
        assert dx == pytest.approx(ex, abs=1e-3) and dy == pytest.approx(ey, abs=1e-3)
    # numbers by hand: front-left corner = (5 + .455 cos30 - .25 sin30, 3 + .455 sin30 + .25 cos30)
    assert drawn[0] == pytest.approx((5.269, HEIGHT - 3.444), abs=1e-3)
    assert robot_corners(snapshot["robot"])[0] == pytest.approx((5.269, 3.444), abs=1e-3)
    # box sides keep their lengths
    assert math.dist(drawn[0], drawn[1]) == pytest.approx(0.5, abs=1e-3)
    assert math.dist(drawn[1], drawn[2]) == pytest.approx(0.91, abs=1e-3)


def test_path_goal_and_caption() -> None:
    root = _parse(render_svg(_geometry(), _snapshot(), title="Run <7> & co"))
    (path,) = _by_class(root, "polyline", "path")
    assert _points(path.get("points", ""))[-1] == pytest.approx((11.0, HEIGHT - 4.0))
    assert _by_class(root, "g", "goal")
    texts = " | ".join(t.text or "" for t in root.iter(SVG + "text"))
    assert "Run <7> & co" in texts
    assert "t = 12.3 s" in texts
    assert "conflict #2 · game 1 · 2 opponents (principal 4)" in texts
    assert "mission: urgent" in texts
    assert "decision pending" in texts


def test_scale_sets_the_pixel_size() -> None:
    root = _parse(render_svg(_geometry(), _snapshot(), scale=10.0))
    view = [float(v) for v in root.get("viewBox", "").split()]
    assert float(root.get("width", "0")) == pytest.approx(view[2] * 10.0)
    assert float(root.get("height", "0")) == pytest.approx(view[3] * 10.0)


def test_sparse_snapshot_renders() -> None:
    snapshot = {
        "t": 0.0,
        "robot": {"x": 1.0, "y": 2.5, "heading": 0.0},
        "pedestrians": [],
        "conflict": None,
    }
    root = _parse(render_svg(_geometry(), snapshot))
    assert not _by_class(root, "path", "cone")
    assert not _by_class(root, "circle", "opponent")
    assert len(_by_class(root, "polygon", "robot")) == 1
    texts = " | ".join(t.text or "" for t in root.iter(SVG + "text"))
    assert "no conflict" in texts


def test_bazaar_map_svg() -> None:
    market = load_map("bazaar")
    svg = render_map_svg(market.to_json())
    root = _parse(svg)
    assert len(_by_class(root, "polygon", "stall")) == len(market.stalls)
    assert len(_by_class(root, "circle", "entrance")) == len(market.shops)
    names = {t.text for t in _by_class(root, "text", "shop-name")}
    assert names == {shop.name for shop in market.shops}
    assert len(_by_class(root, "path", "gate")) == len(market.gates)
    assert not _by_class(root, "circle", "pedestrian")

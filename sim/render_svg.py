"""Standalone SVG pictures of the market and of simulation frames (stdlib only).

``render_map_svg(map_geometry)`` draws the plain map; ``render_svg(map_geometry, snapshot)``
draws one frame of ``world.snapshot()`` (schemas in ``docs/contracts.md``) over it.

Coordinates: the SVG's user unit is the metre. A world point (x, y) is drawn at
(x, height − y), so north (y up) is at the top of the picture; ``scale`` only sets the
pixel size of the picture (px per metre). Angles in the snapshot are radians,
counter-clockwise from +x; under the y flip they become clockwise on screen, so an
agent's local frame is placed with ``rotate(-degrees(heading))``.

What is drawn, bottom to top:

* floor, gates (gaps in the walls, marked by a tick on each side), stalls (filled
  polygons; each shop's name is written inside the stall its entrance faces), shop
  entrances (small dots), walls (thick lines); the robot's start (ring) and goal (a flag
  on a pole with a cross at its foot);
* for every agent (pedestrians and robot), its **zones** from ``zones``:

  - *social distance* (outer, ``zones.social``) and *personal space* (inner,
    ``zones.personal``) as faint outlines. They are measured edge-to-edge from the body,
    and oriented: ahead of the heading a distance counts fully, behind it is stretched
    by ``rear_factor``, so a zone of size r reaches r in front of the body but only
    r / rear_factor behind it, and r to the sides. Drawn as an "egg" in the agent's
    frame: the front half is a half-ellipse with semi-axes (e_f + r, e_s + r), the rear
    half a half-ellipse with semi-axes (e_f + r / rear_factor, e_s + r), where e_f and
    e_s are the body's forward and sideways extents (the radius for a pedestrian;
    half the length and half the width for the robot's box);
  - its *movement cone* as a translucent circular sector: apex at the agent's centre,
    axis along its velocity (its heading if it has none), radius ``cone.radius`` and
    half-angle ``cone.half_angle``; nothing when ``cone`` is null;

* the robot's planned path (dashed polyline) and the robot as a box of
  ``length`` × ``width`` rotated by its heading, with a nose mark at its front;
* pedestrians as circles of their radius with a heading tick (dwelling ones paler);
* the opponents of the conflict in progress ringed, the principal one with a thicker,
  darker ring;
* a caption band under the map: time and step, conflict index / game / opponents,
  mission urgency, delay and costs, whether a decision is pending, and a legend.

Element classes (for tests and styling): ``pedestrian`` (body circles), ``robot``
(the box polygon), ``cone``, ``zone personal``, ``zone social``, ``path``, ``goal``,
``stall``, ``wall``, ``entrance``, ``opponent`` and ``opponent principal`` (rings).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any
from xml.sax.saxutils import escape, quoteattr

__all__ = ["render_map_svg", "render_svg", "robot_corners"]

MARGIN_M = 1.0  # blank border around the map (m)
CAPTION_M = 4.2  # height of the caption band under the map (m)
FONT = "DejaVu Sans, Verdana, Arial, sans-serif"

FLOOR = "#f1e4c3"
FLOOR_EDGE = "#d9c79c"
WALL = "#5a3a1f"
STALL_FILLS = ("#c8773f", "#b4603a", "#d19a4c", "#a8663c", "#c98a5a")
STALL_EDGE = "#6e3f1d"
ENTRANCE = "#6b3b12"
PED = "#2f66b0"
PED_DWELL = "#8fb0d8"
ROBOT = "#2e7d32"
ROBOT_PATH = "#2e7d32"
CONE = "#f39c12"
PERSONAL = "#d35400"
SOCIAL = "#7f8c8d"
GOAL = "#c0392b"
OPPONENT = "#e67e22"
PRINCIPAL = "#c0392b"


# --------------------------------------------------------------------------- helpers


def _f(value: float) -> str:
    """Compact number for SVG attributes (3 decimals, no trailing zeros)."""
    text = f"{value:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _num(value: Any, default: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return default
    number = float(value)
    return number if math.isfinite(number) else default


def _attrs(attributes: Mapping[str, Any]) -> str:
    parts = []
    for key, value in attributes.items():
        if value is None:
            continue
        text = _f(value) if isinstance(value, float) else str(value)
        parts.append(f" {key.rstrip('_').replace('_', '-')}={quoteattr(text)}")
    return "".join(parts)


def _el(tag: str, attributes: Mapping[str, Any], body: str | None = None) -> str:
    if body is None:
        return f"<{tag}{_attrs(attributes)}/>"
    return f"<{tag}{_attrs(attributes)}>{body}</{tag}>"


class _Canvas:
    """Collects SVG elements in world coordinates (m), flipping y."""

    def __init__(self, width: float, height: float) -> None:
        self.width = width
        self.height = height
        self.parts: list[str] = []

    def xy(self, x: float, y: float) -> tuple[float, float]:
        return (x, self.height - y)

    def pts(self, points: Iterable[Sequence[float]]) -> str:
        out = []
        for p in points:
            sx, sy = self.xy(_num(p[0]), _num(p[1]))
            out.append(f"{_f(sx)},{_f(sy)}")
        return " ".join(out)

    def add(self, text: str) -> None:
        self.parts.append(text)

    def open_group(self, **attributes: Any) -> None:
        self.parts.append(f"<g{_attrs(attributes)}>")

    def close_group(self) -> None:
        self.parts.append("</g>")

    def text(
        self, x: float, y: float, content: str, *, world: bool = True, **attributes: Any
    ) -> None:
        sx, sy = self.xy(x, y) if world else (x, y)
        self.add(_el("text", {"x": sx, "y": sy, **attributes}, escape(content)))


def _polygon_centroid(points: Sequence[tuple[float, float]]) -> tuple[float, float]:
    area = 0.0
    cx = cy = 0.0
    n = len(points)
    for i in range(n):
        x1, y1 = points[i]
        x2, y2 = points[(i + 1) % n]
        cross = x1 * y2 - x2 * y1
        area += cross
        cx += (x1 + x2) * cross
        cy += (y1 + y2) * cross
    if abs(area) < 1e-12:
        return (sum(p[0] for p in points) / n, sum(p[1] for p in points) / n)
    return (cx / (3.0 * area), cy / (3.0 * area))


def _closest_on_polygon(
    p: tuple[float, float], points: Sequence[tuple[float, float]]
) -> tuple[float, tuple[float, float]]:
    best = (math.inf, points[0])
    n = len(points)
    for i in range(n):
        (ax, ay), (bx, by) = points[i], points[(i + 1) % n]
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        t = (
            0.0
            if length2 <= 0
            else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
        )
        q = (ax + t * dx, ay + t * dy)
        d = math.dist(p, q)
        if d < best[0]:
            best = (d, q)
    return best


def _as_points(raw: Any) -> list[tuple[float, float]]:
    if not isinstance(raw, list | tuple):
        return []
    out = []
    for p in raw:
        if isinstance(p, list | tuple) and len(p) >= 2:
            out.append((_num(p[0]), _num(p[1])))
    return out


# --------------------------------------------------------------------------- map layer


def _draw_map(canvas: _Canvas, geometry: Mapping[str, Any]) -> None:
    w, h = canvas.width, canvas.height
    canvas.add(
        _el(
            "rect",
            {
                "class": "floor",
                "x": 0.0,
                "y": 0.0,
                "width": w,
                "height": h,
                "fill": FLOOR,
                "stroke": FLOOR_EDGE,
                "stroke-width": 0.05,
            },
        )
    )
    # faint 5 m grid (helps read distances)
    grid = []
    for grid_x in range(5, int(w), 5):
        grid.append(f"M{grid_x},0V{_f(h)}")
    for grid_y in range(5, int(h), 5):
        grid.append(f"M0,{_f(h - grid_y)}H{_f(w)}")
    if grid:
        canvas.add(
            _el(
                "path",
                {
                    "class": "grid",
                    "d": "".join(grid),
                    "stroke": FLOOR_EDGE,
                    "stroke-width": 0.03,
                    "fill": "none",
                },
            )
        )

    stalls = [_as_points(s) for s in geometry.get("stalls") or []]
    stalls = [s for s in stalls if len(s) >= 3]
    canvas.open_group(class_="stalls")
    for i, poly in enumerate(stalls):
        canvas.add(
            _el(
                "polygon",
                {
                    "class": "stall",
                    "points": canvas.pts(poly),
                    "fill": STALL_FILLS[i % len(STALL_FILLS)],
                    "stroke": STALL_EDGE,
                    "stroke-width": 0.06,
                    "stroke-linejoin": "round",
                },
            )
        )
    canvas.close_group()

    shops = [s for s in geometry.get("shops") or [] if isinstance(s, Mapping)]
    canvas.open_group(class_="shops")
    for shop in shops:
        x, y = _num(shop.get("x")), _num(shop.get("y"))
        name = str(shop.get("name", ""))
        canvas.add(
            _el(
                "circle",
                {
                    "class": "entrance",
                    "cx": canvas.xy(x, y)[0],
                    "cy": canvas.xy(x, y)[1],
                    "r": 0.12,
                    "fill": ENTRANCE,
                },
                _el("title", {}, escape(name)),
            )
        )
        label = _shop_label((x, y), name, stalls)
        if label is not None:
            lx, ly, font_size = label
            canvas.text(
                lx,
                ly,
                name,
                class_="shop-name",
                font_size=font_size,
                text_anchor="middle",
                dominant_baseline="central",
                fill="#fff8e8",
                font_family=FONT,
            )
    canvas.close_group()

    canvas.open_group(class_="walls", stroke=WALL, stroke_width=0.3, stroke_linecap="square")
    for seg in geometry.get("walls") or []:
        ends = _as_points(seg)
        if len(ends) != 2:
            continue
        (x1, y1), (x2, y2) = canvas.xy(*ends[0]), canvas.xy(*ends[1])
        canvas.add(_el("line", {"class": "wall", "x1": x1, "y1": y1, "x2": x2, "y2": y2}))
    canvas.close_group()

    gates = _as_points(geometry.get("gates") or [])
    canvas.open_group(class_="gates")
    for gx, gy in gates:
        sx, sy = canvas.xy(gx, gy)
        canvas.add(
            _el(
                "path",
                {
                    "class": "gate",
                    "d": _gate_arrow(gx, gy, w, h, sx, sy),
                    "fill": "none",
                    "stroke": WALL,
                    "stroke-width": 0.12,
                    "stroke-linecap": "round",
                    "stroke-linejoin": "round",
                },
            )
        )
    canvas.close_group()

    start = _as_points([geometry.get("robot_start")]) if geometry.get("robot_start") else []
    for x, y in start:
        sx, sy = canvas.xy(x, y)
        canvas.add(
            _el(
                "circle",
                {
                    "class": "start",
                    "cx": sx,
                    "cy": sy,
                    "r": 0.35,
                    "fill": "none",
                    "stroke": ROBOT,
                    "stroke-width": 0.1,
                },
            )
        )
        canvas.text(
            x, y - 0.8, "start", font_size=0.45, text_anchor="middle", fill=ROBOT, font_family=FONT
        )
    goal = _as_points([geometry.get("robot_goal")]) if geometry.get("robot_goal") else []
    for x, y in goal:
        _draw_goal(canvas, x, y)


def _gate_arrow(gx: float, gy: float, w: float, h: float, sx: float, sy: float) -> str:
    """A double-headed arrow across the gap, pointing in/out of the market."""
    # inward normal from the nearest border
    distances = {(1.0, 0.0): gx, (-1.0, 0.0): w - gx, (0.0, 1.0): gy, (0.0, -1.0): h - gy}
    nx, ny = min(distances, key=lambda k: distances[k])
    dx, dy = nx, -ny  # screen direction (y flipped)
    a = (sx - 0.6 * dx, sy - 0.6 * dy)
    b = (sx + 0.6 * dx, sy + 0.6 * dy)
    px, py = -dy, dx
    head = 0.3

    def tip(t: tuple[float, float], sign: float) -> str:
        bx, by = t[0] - sign * head * dx, t[1] - sign * head * dy
        return (
            f"M{_f(bx + head * px)},{_f(by + head * py)}L{_f(t[0])},{_f(t[1])}"
            f"L{_f(bx - head * px)},{_f(by - head * py)}"
        )

    return f"M{_f(a[0])},{_f(a[1])}L{_f(b[0])},{_f(b[1])}" + tip(b, 1.0) + tip(a, -1.0)


LABEL_FONT_M = 0.42  # largest shop-name font (m)
_CHAR_EM = 0.6  # rough advance of one character, in ems


def _chords(poly: Sequence[tuple[float, float]], y: float) -> list[tuple[float, float]]:
    """Intervals of x where the horizontal line at ``y`` is inside ``poly``."""
    xs = []
    n = len(poly)
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            xs.append(x1 + (y - y1) * (x2 - x1) / (y2 - y1))
    xs.sort()
    return [(xs[i], xs[i + 1]) for i in range(0, len(xs) - 1, 2)]


def _shop_label(
    entrance: tuple[float, float], name: str, stalls: Sequence[Sequence[tuple[float, float]]]
) -> tuple[float, float, float] | None:
    """(x, y, font size) of a shop's name inside the stall its entrance faces.

    Wanted: 0.75 m behind the closest point of the stall's face; the text is then moved
    and shrunk so that it fits the stall's width (diagonal stalls are triangles).
    """
    best: tuple[float, tuple[float, float], int] | None = None
    for i, poly in enumerate(stalls):
        d, q = _closest_on_polygon(entrance, poly)
        if best is None or d < best[0]:
            best = (d, q, i)
    if best is None or best[0] <= 1e-9 or not name:
        return None
    d, (qx, qy), index = best
    poly = stalls[index]
    ux, uy = (qx - entrance[0]) / d, (qy - entrance[1]) / d
    want_x, want_y = qx + 0.75 * ux, qy + 0.75 * uy
    ys = [p[1] for p in poly]
    lo, hi = min(ys), max(ys)
    candidates: list[tuple[float, float, float, float]] = []  # (-font, |dy|, x, y)
    steps = max(1, int((hi - lo) / 0.05))
    for k in range(steps + 1):
        y = lo + (hi - lo) * k / steps
        half = 0.5 * LABEL_FONT_M
        if y - half < lo - 1e-9 or y + half > hi + 1e-9:
            continue
        for a, b in _chords(poly, y):
            # the text box must fit at its top and bottom edge too
            top = _span_around(_chords(poly, y + half), a, b)
            bottom = _span_around(_chords(poly, y - half), a, b)
            left = max(a, top[0], bottom[0])
            right = min(b, top[1], bottom[1])
            if right <= left:
                continue
            fitted = min(LABEL_FONT_M, 0.9 * (right - left) / (_CHAR_EM * max(1, len(name))))
            if fitted < 0.2:
                continue
            half_text = 0.5 * _CHAR_EM * fitted * len(name)
            x = min(max(want_x, left + half_text), right - half_text)
            candidates.append((-round(fitted, 2), abs(y - want_y) + abs(x - want_x), x, y))
    if not candidates:
        cx, cy = _polygon_centroid(poly)
        return (cx, cy, 0.2)
    neg_font, _, x, y = min(candidates)
    return (x, y, -neg_font)


def _span_around(spans: list[tuple[float, float]], a: float, b: float) -> tuple[float, float]:
    """The chord (of ``spans``) overlapping [a, b] the most, or an empty one."""
    best = (0.0, 0.0)
    best_overlap = 0.0
    for left, right in spans:
        overlap = min(b, right) - max(a, left)
        if overlap > best_overlap:
            best, best_overlap = (left, right), overlap
    return best if best_overlap > 0 else (a, a)


def _draw_goal(canvas: _Canvas, x: float, y: float) -> None:
    sx, sy = canvas.xy(x, y)
    c = 0.3
    d = (
        f"M{_f(sx - c)},{_f(sy - c)}L{_f(sx + c)},{_f(sy + c)}"
        f"M{_f(sx - c)},{_f(sy + c)}L{_f(sx + c)},{_f(sy - c)}"
    )
    canvas.open_group(class_="goal")
    canvas.add(_el("path", {"d": d, "stroke": GOAL, "stroke-width": 0.1, "fill": "none"}))
    canvas.add(
        _el(
            "line",
            {"x1": sx, "y1": sy, "x2": sx, "y2": sy - 1.6, "stroke": "#333", "stroke-width": 0.07},
        )
    )
    flag = [(sx, sy - 1.6), (sx + 0.9, sy - 1.35), (sx, sy - 1.1)]
    canvas.add(
        _el("polygon", {"points": " ".join(f"{_f(a)},{_f(b)}" for a, b in flag), "fill": GOAL})
    )
    canvas.add(
        _el(
            "text",
            {
                "x": sx,
                "y": sy + 0.75,
                "font-size": 0.45,
                "text-anchor": "middle",
                "fill": GOAL,
                "font-family": FONT,
            },
            "goal",
        )
    )
    canvas.close_group()


# --------------------------------------------------------------------------- agents


def _zone_egg(
    canvas: _Canvas,
    x: float,
    y: float,
    heading: float,
    ext_front: float,
    ext_side: float,
    r: float,
    rear_factor: float,
    **attributes: Any,
) -> None:
    """Oriented zone of size ``r`` around a body (see the module docstring)."""
    if r <= 0:
        return
    k = rear_factor if rear_factor > 0 else 1.0
    front = ext_front + r
    back = ext_front + r / k
    side = ext_side + r
    # local frame: +x ahead, +y left (world); on screen y is flipped, handled by rotate(-h)
    d = (
        f"M0,{_f(-side)}A{_f(front)},{_f(side)} 0 0 1 0,{_f(side)}"
        f"A{_f(back)},{_f(side)} 0 0 1 0,{_f(-side)}Z"
    )
    sx, sy = canvas.xy(x, y)
    transform = f"translate({_f(sx)} {_f(sy)}) rotate({_f(-math.degrees(heading))})"
    canvas.add(_el("path", {"d": d, "transform": transform, **attributes}))


def _zones(canvas: _Canvas, agent: Mapping[str, Any], ext_front: float, ext_side: float) -> None:
    zones = agent.get("zones")
    if not isinstance(zones, Mapping):
        return
    x, y, heading = _num(agent.get("x")), _num(agent.get("y")), _num(agent.get("heading"))
    rear = _num(zones.get("rear_factor"), 1.0)
    social = _num(zones.get("social"))
    personal = _num(zones.get("personal"))
    _zone_egg(
        canvas,
        x,
        y,
        heading,
        ext_front,
        ext_side,
        social,
        rear,
        class_="zone social",
        fill="none",
        stroke=SOCIAL,
        stroke_width=0.03,
        stroke_opacity=0.7,
        stroke_dasharray="0.12 0.08",
    )
    _zone_egg(
        canvas,
        x,
        y,
        heading,
        ext_front,
        ext_side,
        personal,
        rear,
        class_="zone personal",
        fill=PERSONAL,
        fill_opacity=0.07,
        stroke=PERSONAL,
        stroke_width=0.03,
        stroke_opacity=0.5,
    )


def _cone(canvas: _Canvas, agent: Mapping[str, Any], agent_class: str) -> None:
    zones = agent.get("zones")
    if not isinstance(zones, Mapping):
        return
    cone = zones.get("cone")
    if not isinstance(cone, Mapping):
        return
    radius = _num(cone.get("radius"))
    half = _num(cone.get("half_angle"))
    if radius <= 0 or half <= 0:
        return
    x, y = _num(agent.get("x")), _num(agent.get("y"))
    vx, vy = _num(agent.get("vx")), _num(agent.get("vy"))
    axis = math.atan2(vy, vx) if math.hypot(vx, vy) > 1e-9 else _num(agent.get("heading"))
    apex = canvas.xy(x, y)
    if half >= math.pi - 1e-9:
        sx, sy = apex
        d = (
            f"M{_f(sx - radius)},{_f(sy)}A{_f(radius)},{_f(radius)} 0 1 0 {_f(sx + radius)},"
            f"{_f(sy)}A{_f(radius)},{_f(radius)} 0 1 0 {_f(sx - radius)},{_f(sy)}Z"
        )
    else:
        p1 = canvas.xy(x + radius * math.cos(axis - half), y + radius * math.sin(axis - half))
        p2 = canvas.xy(x + radius * math.cos(axis + half), y + radius * math.sin(axis + half))
        large = 1 if 2 * half > math.pi else 0
        # world counter-clockwise from p1 to p2 is screen sweep-flag 0 under the y flip
        d = (
            f"M{_f(apex[0])},{_f(apex[1])}L{_f(p1[0])},{_f(p1[1])}"
            f"A{_f(radius)},{_f(radius)} 0 {large} 0 {_f(p2[0])},{_f(p2[1])}Z"
        )
    canvas.add(
        _el(
            "path",
            {
                "class": "cone",
                "data-agent": agent_class,
                "d": d,
                "fill": CONE,
                "fill-opacity": 0.16,
                "stroke": CONE,
                "stroke-opacity": 0.45,
                "stroke-width": 0.03,
            },
        )
    )


def robot_corners(robot: Mapping[str, Any]) -> list[tuple[float, float]]:
    """World corners of the robot's box (front-left, front-right, rear-right, rear-left)."""
    x, y, h = _num(robot.get("x")), _num(robot.get("y")), _num(robot.get("heading"))
    half_l = _num(robot.get("length"), 0.91) / 2.0
    half_w = _num(robot.get("width"), 0.5) / 2.0
    c, s = math.cos(h), math.sin(h)
    local = [(half_l, half_w), (half_l, -half_w), (-half_l, -half_w), (-half_l, half_w)]
    return [(x + c * u - s * v, y + s * u + c * v) for u, v in local]


def _draw_robot(canvas: _Canvas, robot: Mapping[str, Any]) -> None:
    x, y, h = _num(robot.get("x")), _num(robot.get("y")), _num(robot.get("heading"))
    corners = robot_corners(robot)
    canvas.add(
        _el(
            "polygon",
            {
                "class": "robot",
                "id": "robot",
                "points": canvas.pts(corners),
                "fill": ROBOT,
                "fill-opacity": 0.9,
                "stroke": "#1b4d1e",
                "stroke-width": 0.05,
            },
            _el("title", {}, "robot"),
        )
    )
    half_l = _num(robot.get("length"), 0.91) / 2.0
    nose = canvas.xy(x + math.cos(h) * half_l, y + math.sin(h) * half_l)
    centre = canvas.xy(x, y)
    canvas.add(
        _el(
            "line",
            {
                "class": "heading",
                "x1": centre[0],
                "y1": centre[1],
                "x2": nose[0],
                "y2": nose[1],
                "stroke": "#ffffff",
                "stroke-width": 0.08,
            },
        )
    )


def _draw_pedestrian(canvas: _Canvas, ped: Mapping[str, Any]) -> None:
    x, y, h = _num(ped.get("x")), _num(ped.get("y")), _num(ped.get("heading"))
    r = _num(ped.get("radius"), 0.25)
    sx, sy = canvas.xy(x, y)
    dwelling = bool(ped.get("dwelling"))
    pid = ped.get("id")
    title = f"pedestrian {pid}" + (" (dwelling)" if dwelling else "")
    canvas.add(
        _el(
            "circle",
            {
                "class": "pedestrian",
                "id": f"ped-{pid}",
                "cx": sx,
                "cy": sy,
                "r": r,
                "fill": PED_DWELL if dwelling else PED,
                "stroke": "#1d3f6e",
                "stroke-width": 0.04,
            },
            _el("title", {}, escape(title)),
        )
    )
    tip = canvas.xy(x + math.cos(h) * (r + 0.18), y + math.sin(h) * (r + 0.18))
    canvas.add(
        _el(
            "line",
            {
                "class": "heading",
                "x1": sx,
                "y1": sy,
                "x2": tip[0],
                "y2": tip[1],
                "stroke": "#1d3f6e",
                "stroke-width": 0.07,
                "stroke-linecap": "round",
            },
        )
    )


# --------------------------------------------------------------------------- caption


def _caption_lines(snapshot: Mapping[str, Any]) -> list[str]:
    t = _num(snapshot.get("t"))
    step = snapshot.get("step")
    first = f"t = {t:.1f} s" + (f" · step {step}" if step is not None else "")
    if snapshot.get("done"):
        first += " · episode over"
    lines = [first]
    conflict = snapshot.get("conflict")
    if isinstance(conflict, Mapping):
        opponents = list(conflict.get("opponents") or [])
        text = (
            f"conflict #{conflict.get('index', '?')} · game {conflict.get('game', '?')} · "
            f"{len(opponents)} opponent{'s' if len(opponents) != 1 else ''}"
        )
        if conflict.get("principal") is not None:
            text += f" (principal {conflict.get('principal')})"
        if snapshot.get("pending"):
            text += " · decision pending: C or D?"
        lines.append(text)
    else:
        lines.append("no conflict")
    mission = snapshot.get("mission")
    if isinstance(mission, Mapping):
        urgency = "urgent" if mission.get("urgent") else "non-urgent"
        text = (
            f"mission: {urgency} · clock {_num(mission.get('clock_s')):.1f} s · "
            f"delay {_num(mission.get('delay_s')):.1f} s · cost {_num(mission.get('cost')):.1f}"
        )
        if mission.get("time_limit_s") is not None:
            text += f" · limit {_num(mission.get('time_limit_s')):.0f} s"
        lines.append(text)
    costs = snapshot.get("costs")
    if isinstance(costs, Mapping):
        lines.append(
            f"costs: social {_num(costs.get('social')):.1f} · "
            f"mission {_num(costs.get('mission')):.1f} · "
            f"contacts {int(_num(costs.get('contacts')))}"
        )
    return lines


def _legend(canvas: _Canvas, x0: float, y0: float, max_width: float) -> float:
    """Legend swatches in screen coordinates (m, y down) from (x0, y0), wrapped to
    ``max_width``; returns the y of its last row."""
    items: list[tuple[str, str]] = [
        ("pedestrian", _el("circle", {"cx": 0.25, "cy": 0.0, "r": 0.22, "fill": PED})),
        ("robot", _el("rect", {"x": 0.0, "y": -0.15, "width": 0.55, "height": 0.3, "fill": ROBOT})),
        (
            "personal space",
            _el(
                "circle",
                {
                    "cx": 0.25,
                    "cy": 0.0,
                    "r": 0.22,
                    "fill": PERSONAL,
                    "fill-opacity": 0.15,
                    "stroke": PERSONAL,
                    "stroke-width": 0.04,
                },
            ),
        ),
        (
            "social distance",
            _el(
                "circle",
                {
                    "cx": 0.25,
                    "cy": 0.0,
                    "r": 0.22,
                    "fill": "none",
                    "stroke": SOCIAL,
                    "stroke-width": 0.04,
                    "stroke-dasharray": "0.12 0.08",
                },
            ),
        ),
        (
            "movement cone",
            _el(
                "path",
                {
                    "d": "M0,0L0.55,-0.25A0.6,0.6 0 0 1 0.55,0.25Z",
                    "fill": CONE,
                    "fill-opacity": 0.35,
                },
            ),
        ),
        (
            "planned path",
            _el(
                "line",
                {
                    "x1": 0.0,
                    "y1": 0.0,
                    "x2": 0.55,
                    "y2": 0.0,
                    "stroke": ROBOT_PATH,
                    "stroke-width": 0.08,
                    "stroke-dasharray": "0.15 0.1",
                },
            ),
        ),
        (
            "opponent",
            _el(
                "circle",
                {
                    "cx": 0.25,
                    "cy": 0.0,
                    "r": 0.22,
                    "fill": "none",
                    "stroke": OPPONENT,
                    "stroke-width": 0.07,
                },
            ),
        ),
        (
            "principal",
            _el(
                "circle",
                {
                    "cx": 0.25,
                    "cy": 0.0,
                    "r": 0.22,
                    "fill": "none",
                    "stroke": PRINCIPAL,
                    "stroke-width": 0.14,
                },
            ),
        ),
    ]
    x, y = x0, y0
    for label, swatch in items:
        item_width = 0.75 + 0.27 * len(label)
        if x > x0 and x + item_width > x0 + max_width:
            x, y = x0, y + 0.7
        canvas.add(f'<g transform="translate({_f(x)} {_f(y)})">{swatch}</g>')
        canvas.add(
            _el(
                "text",
                {
                    "x": x + 0.75,
                    "y": y,
                    "font-size": 0.45,
                    "dominant-baseline": "central",
                    "fill": "#333",
                    "font-family": FONT,
                },
                escape(label),
            )
        )
        x += item_width + 0.6
    return y


# --------------------------------------------------------------------------- documents


def _document(
    geometry: Mapping[str, Any],
    scale: float,
    title: str,
    body: str,
    caption: list[str],
    legend: bool,
) -> str:
    w = _num(geometry.get("width"), 40.0)
    h = _num(geometry.get("height"), 30.0)
    # caption band (screen coordinates, m): lines of text, then the legend
    chars = max([len(title)] + [len(line) for line in caption])
    content_w = max(w, 0.3 * chars)
    canvas = _Canvas(w, h)
    y = h + MARGIN_M + 0.4
    for line in caption:
        canvas.add(
            _el(
                "text",
                {
                    "class": "caption",
                    "x": 0.0,
                    "y": y,
                    "font-size": 0.5,
                    "fill": "#222",
                    "font-family": FONT,
                },
                escape(line),
            )
        )
        y += 0.6
    if legend:
        y = _legend(canvas, 0.0, y + 0.2, content_w) + 0.6
    view_w = content_w + 2 * MARGIN_M
    view_h = y + MARGIN_M + 0.9
    head = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" '
        f'width="{_f(view_w * scale)}" height="{_f(view_h * scale)}" '
        f'viewBox="{_f(-MARGIN_M)} {_f(-MARGIN_M - 0.9)} {_f(view_w)} {_f(view_h)}">'
    )
    parts = [
        head,
        _el("title", {}, escape(title)),
        _el(
            "rect",
            {
                "x": -MARGIN_M,
                "y": -MARGIN_M - 0.9,
                "width": view_w,
                "height": view_h,
                "fill": "#fbf7ee",
            },
        ),
        _el(
            "text",
            {
                "class": "title",
                "x": 0.0,
                "y": -0.35,
                "font-size": 0.7,
                "font-weight": "bold",
                "fill": "#3b2a17",
                "font-family": FONT,
            },
            escape(title),
        ),
        body,
    ]
    parts.extend(canvas.parts)
    parts.append("</svg>\n")
    return "\n".join(parts)


def render_map_svg(
    map_geometry: Mapping[str, Any], *, scale: float = 20.0, title: str | None = None
) -> str:
    """A standalone SVG of the plain map (``world.map_geometry()`` / ``MarketMap.to_json()``)."""
    w = _num(map_geometry.get("width"), 40.0)
    h = _num(map_geometry.get("height"), 30.0)
    canvas = _Canvas(w, h)
    _draw_map(canvas, map_geometry)
    name = str(map_geometry.get("name", "map"))
    stalls = len(map_geometry.get("stalls") or [])
    shops = len(map_geometry.get("shops") or [])
    caption = [
        f"{name}: {w:g} m × {h:g} m · {stalls} stalls · {shops} shops · "
        f"{len(map_geometry.get('gates') or [])} gates · 5 m grid"
    ]
    return _document(map_geometry, scale, title or name, "\n".join(canvas.parts), caption, False)


def render_svg(
    map_geometry: Mapping[str, Any],
    snapshot: Mapping[str, Any],
    *,
    scale: float = 20.0,
    title: str | None = None,
) -> str:
    """A standalone SVG of one simulation frame (``world.snapshot()``) over its map."""
    w = _num(map_geometry.get("width"), 40.0)
    h = _num(map_geometry.get("height"), 30.0)
    canvas = _Canvas(w, h)
    _draw_map(canvas, map_geometry)

    robot = snapshot.get("robot")
    robot = robot if isinstance(robot, Mapping) else None
    pedestrians = [p for p in snapshot.get("pedestrians") or [] if isinstance(p, Mapping)]

    canvas.open_group(class_="zones")
    for ped in pedestrians:
        r = _num(ped.get("radius"), 0.25)
        _zones(canvas, ped, r, r)
    if robot is not None:
        _zones(
            canvas,
            robot,
            _num(robot.get("length"), 0.91) / 2.0,
            _num(robot.get("width"), 0.5) / 2.0,
        )
    canvas.close_group()

    canvas.open_group(class_="cones")
    for ped in pedestrians:
        _cone(canvas, ped, f"ped-{ped.get('id')}")
    if robot is not None:
        _cone(canvas, robot, "robot")
    canvas.close_group()

    if robot is not None:
        path = _as_points(robot.get("path") or [])
        if len(path) >= 2:
            canvas.add(
                _el(
                    "polyline",
                    {
                        "class": "path",
                        "points": canvas.pts(path),
                        "fill": "none",
                        "stroke": ROBOT_PATH,
                        "stroke-width": 0.08,
                        "stroke-dasharray": "0.25 0.15",
                        "stroke-linejoin": "round",
                        "stroke-opacity": 0.85,
                    },
                )
            )

    conflict = snapshot.get("conflict")
    opponents: list[Any] = []
    principal: Any = None
    if isinstance(conflict, Mapping):
        opponents = list(conflict.get("opponents") or [])
        principal = conflict.get("principal")
        if principal is None and opponents:
            principal = opponents[0]

    canvas.open_group(class_="pedestrians")
    for ped in pedestrians:
        _draw_pedestrian(canvas, ped)
    canvas.close_group()

    canvas.open_group(class_="opponents")
    for ped in pedestrians:
        pid = ped.get("id")
        if pid not in opponents and pid != principal:
            continue
        sx, sy = canvas.xy(_num(ped.get("x")), _num(ped.get("y")))
        r = _num(ped.get("radius"), 0.25)
        if pid == principal:
            attributes = {
                "class": "opponent principal",
                "data-id": pid,
                "cx": sx,
                "cy": sy,
                "r": r + 0.22,
                "fill": PRINCIPAL,
                "fill-opacity": 0.12,
                "stroke": PRINCIPAL,
                "stroke-width": 0.14,
            }
        else:
            attributes = {
                "class": "opponent",
                "data-id": pid,
                "cx": sx,
                "cy": sy,
                "r": r + 0.18,
                "fill": "none",
                "stroke": OPPONENT,
                "stroke-width": 0.07,
                "stroke-opacity": 0.9,
            }
        canvas.add(_el("circle", attributes))
    canvas.close_group()

    if robot is not None:
        _draw_robot(canvas, robot)

    name = str(map_geometry.get("name", "map"))
    return _document(
        map_geometry,
        scale,
        title or f"giveway · {name}",
        "\n".join(canvas.parts),
        _caption_lines(snapshot),
        True,
    )

"""Market maps: the static geometry of the simulated bazaar.

A map is a data file in ``sim/maps/`` (JSON, or TOML with the same keys)::

    {"name": "bazaar", "width": 40.0, "height": 30.0,
     "walls":  [[[x1, y1], [x2, y2]], ...],     # outer walls as segments (gaps = gates)
     "stalls": [[[x, y], [x, y], [x, y], ...], ...],   # obstacle polygons (>= 3 points)
     "shops":  [{"name": "Spice Merchant", "x": 2.5, "y": 2.5}, ...],  # entrance points
     "gates":  [[x, y], ...],                    # centres of the gaps where people enter/leave
     "robot_start": [x, y], "robot_goal": [x, y]}

Metres, origin bottom-left, y up. ``MarketMap.to_json()`` gives exactly the
``world.map_geometry()`` schema of ``docs/contracts.md``.

Only the standard library is used here; :func:`load_map` validates every map and raises a
``ValueError`` that says which item of which file is wrong.
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

__all__ = [
    "MarketMap",
    "Point",
    "Polygon",
    "Segment",
    "Shop",
    "available_maps",
    "load_map",
    "point_in_polygon",
    "point_polygon_distance",
    "point_segment_distance",
]

Point = tuple[float, float]
Segment = tuple[Point, Point]
Polygon = tuple[Point, ...]

MAP_SUFFIXES = (".json", ".toml")
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
_REQUIRED_KEYS = (
    "name",
    "width",
    "height",
    "walls",
    "stalls",
    "shops",
    "gates",
    "robot_start",
    "robot_goal",
)
_EPS = 1e-9


# --------------------------------------------------------------------------- geometry


def point_segment_distance(p: Point, a: Point, b: Point) -> float:
    """Euclidean distance (m) from point ``p`` to the segment ``a``–``b``."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    if length2 <= 0.0:
        return math.hypot(p[0] - ax, p[1] - ay)
    t = ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2
    t = min(1.0, max(0.0, t))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def point_in_polygon(p: Point, polygon: Sequence[Point]) -> bool:
    """True if ``p`` lies strictly inside ``polygon`` (even-odd rule; edges count as outside)."""
    x, y = p
    n = len(polygon)
    for i in range(n):
        if point_segment_distance(p, polygon[i], polygon[(i + 1) % n]) <= _EPS:
            return False
    inside = False
    j = n - 1
    for i in range(n):
        xi, yi = polygon[i]
        xj, yj = polygon[j]
        if (yi > y) != (yj > y):
            x_cross = xi + (y - yi) * (xj - xi) / (yj - yi)
            if x < x_cross:
                inside = not inside
        j = i
    return inside


def point_polygon_distance(p: Point, polygon: Sequence[Point]) -> float:
    """Distance (m) from ``p`` to the polygon's area: 0 inside, else distance to its boundary."""
    if point_in_polygon(p, polygon):
        return 0.0
    n = len(polygon)
    return min(point_segment_distance(p, polygon[i], polygon[(i + 1) % n]) for i in range(n))


def _polygon_area(polygon: Sequence[Point]) -> float:
    """Signed area (m²), positive for counter-clockwise polygons."""
    n = len(polygon)
    total = 0.0
    for i in range(n):
        x1, y1 = polygon[i]
        x2, y2 = polygon[(i + 1) % n]
        total += x1 * y2 - x2 * y1
    return total / 2.0


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Shop:
    """A shop's entrance: the point in an aisle where a shopper stands (m)."""

    name: str
    x: float
    y: float

    @property
    def point(self) -> Point:
        return (self.x, self.y)

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "x": self.x, "y": self.y}


@dataclass(frozen=True)
class MarketMap:
    """Static market geometry; validated on construction (``ValueError`` on bad data)."""

    name: str
    width: float  # m, along x
    height: float  # m, along y
    walls: tuple[Segment, ...]
    stalls: tuple[Polygon, ...]
    shops: tuple[Shop, ...]
    gates: tuple[Point, ...]
    robot_start: Point
    robot_goal: Point

    def __post_init__(self) -> None:
        self._validate()

    # -- construction -------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<dict>") -> MarketMap:
        """Build a map from its JSON-like form (the file's content or ``to_json()``)."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: a map must be a JSON object, got {type(data).__name__}")
        missing = [key for key in _REQUIRED_KEYS if key not in data]
        if missing:
            raise ValueError(f"{source}: missing key(s) {', '.join(missing)}")
        name = data["name"]
        if not isinstance(name, str) or not name:
            raise ValueError(f"{source}: 'name' must be a non-empty string")
        try:
            return cls(
                name=name,
                width=_number(data["width"], f"{source}: width"),
                height=_number(data["height"], f"{source}: height"),
                walls=tuple(
                    _segment(seg, f"{source}: walls[{i}]")
                    for i, seg in enumerate(_list(data["walls"], f"{source}: walls"))
                ),
                stalls=tuple(
                    _polygon(poly, f"{source}: stalls[{i}]")
                    for i, poly in enumerate(_list(data["stalls"], f"{source}: stalls"))
                ),
                shops=tuple(
                    _shop(shop, f"{source}: shops[{i}]")
                    for i, shop in enumerate(_list(data["shops"], f"{source}: shops"))
                ),
                gates=tuple(
                    _point(g, f"{source}: gates[{i}]")
                    for i, g in enumerate(_list(data["gates"], f"{source}: gates"))
                ),
                robot_start=_point(data["robot_start"], f"{source}: robot_start"),
                robot_goal=_point(data["robot_goal"], f"{source}: robot_goal"),
            )
        except ValueError as exc:
            message = str(exc)
            if message.startswith(source):
                raise
            raise ValueError(f"{source}: {message}") from None

    # -- views ----------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict in the ``map_geometry`` schema of ``docs/contracts.md``."""
        return {
            "name": self.name,
            "width": self.width,
            "height": self.height,
            "walls": [[list(a), list(b)] for a, b in self.walls],
            "stalls": [[list(p) for p in poly] for poly in self.stalls],
            "shops": [shop.to_json() for shop in self.shops],
            "gates": [list(g) for g in self.gates],
            "robot_start": list(self.robot_start),
            "robot_goal": list(self.robot_goal),
        }

    def shop(self, name: str) -> Shop:
        """The shop called ``name`` (``KeyError`` if there is none)."""
        for shop in self.shops:
            if shop.name == name:
                return shop
        raise KeyError(name)

    def stall_edges(self) -> tuple[Segment, ...]:
        """Every stall's boundary as segments (closing edge included)."""
        edges: list[Segment] = []
        for poly in self.stalls:
            n = len(poly)
            edges.extend((poly[i], poly[(i + 1) % n]) for i in range(n))
        return tuple(edges)

    def obstacle_segments(self) -> tuple[Segment, ...]:
        """Walls plus stall edges: everything a body can collide with."""
        return self.walls + self.stall_edges()

    def clearance(self, p: Point) -> float:
        """Distance (m) from ``p`` to the nearest stall or wall (0 inside a stall)."""
        best = math.inf
        for poly in self.stalls:
            best = min(best, point_polygon_distance(p, poly))
            if best == 0.0:
                return 0.0
        for a, b in self.walls:
            best = min(best, point_segment_distance(p, a, b))
        return best

    def in_bounds(self, p: Point) -> bool:
        return -_EPS <= p[0] <= self.width + _EPS and -_EPS <= p[1] <= self.height + _EPS

    def inside_stall(self, p: Point) -> int | None:
        """Index of the stall that contains ``p`` (strictly), or None."""
        for i, poly in enumerate(self.stalls):
            if point_in_polygon(p, poly):
                return i
        return None

    # -- validation -----------------------------------------------------------------

    def _validate(self) -> None:
        where = f"map {self.name!r}"
        if not (math.isfinite(self.width) and self.width > 0):
            raise ValueError(f"{where}: width must be positive, got {self.width}")
        if not (math.isfinite(self.height) and self.height > 0):
            raise ValueError(f"{where}: height must be positive, got {self.height}")

        check_point = self._check_in_bounds
        for i, (a, b) in enumerate(self.walls):
            check_point(a, f"walls[{i}] end")
            check_point(b, f"walls[{i}] end")
            if math.dist(a, b) <= _EPS:
                raise ValueError(f"{where}: walls[{i}] has zero length")
        for i, poly in enumerate(self.stalls):
            if len(poly) < 3:
                raise ValueError(
                    f"{where}: stalls[{i}] is a polygon with {len(poly)} point(s); "
                    "it needs at least 3"
                )
            for p in poly:
                check_point(p, f"stalls[{i}] corner")
            if abs(_polygon_area(poly)) <= 1e-6:
                raise ValueError(f"{where}: stalls[{i}] has zero area")
        names: set[str] = set()
        for i, shop in enumerate(self.shops):
            what = f"shops[{i}] ({shop.name!r}) entrance"
            if not shop.name:
                raise ValueError(f"{where}: shops[{i}] has an empty name")
            if shop.name in names:
                raise ValueError(f"{where}: shop name {shop.name!r} is used twice")
            names.add(shop.name)
            self._check_free(shop.point, what)
        for i, gate in enumerate(self.gates):
            check_point(gate, f"gates[{i}]")
        self._check_free(self.robot_start, "robot_start")
        self._check_free(self.robot_goal, "robot_goal")

    def _check_in_bounds(self, p: Point, what: str) -> None:
        if not self.in_bounds(p):
            raise ValueError(
                f"map {self.name!r}: {what} {_fmt(p)} is outside the map bounds "
                f"[0, {self.width:g}] x [0, {self.height:g}]"
            )

    def _check_free(self, p: Point, what: str) -> None:
        self._check_in_bounds(p, what)
        inside = self.inside_stall(p)
        if inside is not None:
            raise ValueError(f"map {self.name!r}: {what} {_fmt(p)} is inside stalls[{inside}]")


# --------------------------------------------------------------------------- parsing


def _fmt(p: Point) -> str:
    return f"({p[0]:g}, {p[1]:g})"


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{what} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return number


def _list(value: Any, what: str) -> list[Any]:
    if not isinstance(value, list | tuple):
        raise ValueError(f"{what} must be a list, got {type(value).__name__}")
    return list(value)


def _point(value: Any, what: str) -> Point:
    items = _list(value, what)
    if len(items) != 2:
        raise ValueError(f"{what} must be a point [x, y], got {value!r}")
    return (_number(items[0], f"{what} x"), _number(items[1], f"{what} y"))


def _segment(value: Any, what: str) -> Segment:
    items = _list(value, what)
    if len(items) != 2:
        raise ValueError(f"{what} must be a segment [[x1, y1], [x2, y2]], got {value!r}")
    return (_point(items[0], f"{what}[0]"), _point(items[1], f"{what}[1]"))


def _polygon(value: Any, what: str) -> Polygon:
    items = _list(value, what)
    if len(items) < 3:
        raise ValueError(f"{what} is a polygon with {len(items)} point(s); it needs at least 3")
    return tuple(_point(p, f"{what}[{j}]") for j, p in enumerate(items))


def _shop(value: Any, what: str) -> Shop:
    if not isinstance(value, Mapping):
        raise ValueError(f"{what} must be an object {{name, x, y}}, got {value!r}")
    missing = [key for key in ("name", "x", "y") if key not in value]
    if missing:
        raise ValueError(f"{what} is missing {', '.join(missing)}")
    name = value["name"]
    if not isinstance(name, str):
        raise ValueError(f"{what} name must be a string, got {name!r}")
    return Shop(name=name, x=_number(value["x"], f"{what} x"), y=_number(value["y"], f"{what} y"))


# --------------------------------------------------------------------------- loading


def _maps_dir() -> Any:
    """The packaged ``sim/maps`` directory as an importlib.resources Traversable."""
    return resources.files("sim") / "maps"


def available_maps() -> list[str]:
    """Names of the maps shipped in ``sim/maps/`` (sorted)."""
    names: set[str] = set()
    for entry in _iter_dir(_maps_dir()):
        name = entry.name
        for suffix in MAP_SUFFIXES:
            if name.endswith(suffix) and entry.is_file():
                names.add(name[: -len(suffix)])
    return sorted(names)


def _iter_dir(directory: Any) -> Iterable[Any]:
    try:
        return list(directory.iterdir())
    except (FileNotFoundError, NotADirectoryError):
        return []


def _parse(text: str, suffix: str, source: str) -> Any:
    try:
        if suffix == ".toml":
            return tomllib.loads(text)
        return json.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{source}: not valid {suffix[1:].upper()}: {exc}") from None


def _looks_like_path(value: str) -> bool:
    return (
        "/" in value
        or os.sep in value
        or (os.altsep is not None and os.altsep in value)
        or value.endswith(MAP_SUFFIXES)
    )


def load_map(name_or_path: str | os.PathLike[str] = "bazaar") -> MarketMap:
    """Load and validate a map.

    A bare name (``"bazaar"``) loads ``sim/maps/<name>.json`` (or ``.toml``) from the
    package; anything that looks like a path (has a separator or a ``.json``/``.toml``
    suffix, or is a ``PathLike``) loads that file. Raises ``ValueError`` for an unknown
    name (listing the known maps), a missing file or invalid content.
    """
    if isinstance(name_or_path, os.PathLike) or _looks_like_path(str(name_or_path)):
        path = Path(os.fspath(name_or_path))
        if not path.is_file():
            raise ValueError(f"map file not found: {path}")
        suffix = path.suffix.lower() if path.suffix.lower() in MAP_SUFFIXES else ".json"
        text = path.read_text(encoding="utf-8")
        return MarketMap.from_dict(_parse(text, suffix, str(path)), source=str(path))

    name = str(name_or_path)
    if _NAME_RE.match(name):
        directory = _maps_dir()
        for suffix in MAP_SUFFIXES:
            entry = directory / f"{name}{suffix}"
            if entry.is_file():
                source = f"sim/maps/{name}{suffix}"
                text = entry.read_text(encoding="utf-8")
                return MarketMap.from_dict(_parse(text, suffix, source), source=source)
    known = ", ".join(available_maps()) or "(none)"
    raise ValueError(f"unknown map {name!r}; known maps: {known}")

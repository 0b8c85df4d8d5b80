"""The market maps: loading, validation and the geometry of the default bazaar."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.market import MarketMap, Shop, available_maps, load_map

GRID = 0.25  # m, like the navigation grid
CLEARANCE = 0.5  # m: robot half-width 0.25 + inflation 0.25
MIN_AISLE = 2.0  # m


@pytest.fixture(scope="module")
def bazaar() -> MarketMap:
    return load_map("bazaar")


# --------------------------------------------------------------------------- numpy geometry


def _segments(market: MarketMap) -> np.ndarray:
    """All walls and stall edges as an (n, 4) array x1, y1, x2, y2."""
    segs = [(a[0], a[1], b[0], b[1]) for a, b in market.walls]
    for poly in market.stalls:
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            segs.append((a[0], a[1], b[0], b[1]))
    return np.asarray(segs, dtype=float)


def _distance_to_segments(points: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """(m,) distance of each of (m, 2) points to the nearest of the segments."""
    px = points[:, 0:1]
    py = points[:, 1:2]
    ax, ay, bx, by = (segs[:, k][None, :] for k in range(4))
    dx, dy = bx - ax, by - ay
    length2 = np.maximum(dx * dx + dy * dy, 1e-12)
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / length2, 0.0, 1.0)
    return np.hypot(px - (ax + t * dx), py - (ay + t * dy)).min(axis=1)


def _inside_polygon(points: np.ndarray, poly: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Even-odd rule, vectorised over points."""
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), dtype=bool)
    xs = np.array([p[0] for p in poly])
    ys = np.array([p[1] for p in poly])
    for i in range(len(poly)):
        j = i - 1
        crosses = (ys[i] > y) != (ys[j] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = xs[i] + (y - ys[i]) * (xs[j] - xs[i]) / (ys[j] - ys[i])
        inside ^= crosses & (x < x_cross)
    return inside


def _strictly_inside(points: np.ndarray, poly: tuple[tuple[float, float], ...]) -> np.ndarray:
    edges = np.array([(*poly[i], *poly[(i + 1) % len(poly)]) for i in range(len(poly))])
    return _inside_polygon(points, poly) & (_distance_to_segments(points, edges) > 1e-6)


def _stall_distance(points: np.ndarray, market: MarketMap) -> np.ndarray:
    """Distance of each point to the nearest stall's area (0 inside a stall)."""
    stall_segs = _segments(dataclasses.replace(market, walls=()))
    dist = _distance_to_segments(points, stall_segs)
    for poly in market.stalls:
        dist[_inside_polygon(points, poly)] = 0.0
    return dist


def _free_grid(market: MarketMap, clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """Boolean (ny, nx) grid of cells whose centre is >= clearance from walls and stalls."""
    nx = round(market.width / GRID)
    ny = round(market.height / GRID)
    xs = (np.arange(nx) + 0.5) * GRID
    ys = (np.arange(ny) + 0.5) * GRID
    gx, gy = np.meshgrid(xs, ys)
    centres = np.column_stack([gx.ravel(), gy.ravel()])
    dist = _distance_to_segments(centres, _segments(market))
    for poly in market.stalls:
        dist[_inside_polygon(centres, poly)] = 0.0
    return (dist >= clearance).reshape(ny, nx), centres


def _flood(free: np.ndarray, seed: tuple[int, int]) -> np.ndarray:
    """4-connected flood fill from seed (row, col) over free cells, by repeated dilation."""
    assert free[seed], "the seed cell is blocked"
    reached = np.zeros_like(free)
    reached[seed] = True
    while True:
        grown = reached.copy()
        grown[1:, :] |= reached[:-1, :]
        grown[:-1, :] |= reached[1:, :]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown &= free
        if np.array_equal(grown, reached):
            return reached
        reached = grown


def _cell(p: tuple[float, float], free: np.ndarray) -> tuple[int, int]:
    ny, nx = free.shape
    return (min(ny - 1, int(p[1] / GRID)), min(nx - 1, int(p[0] / GRID)))


def _touches_component(p: tuple[float, float], component: np.ndarray) -> bool:
    """Some cell whose centre lies within one grid step of p is in the component."""
    ny, nx = component.shape
    row, col = _cell(p, component)
    for r in range(max(0, row - 1), min(ny, row + 2)):
        for c in range(max(0, col - 1), min(nx, col + 2)):
            centre = ((c + 0.5) * GRID, (r + 0.5) * GRID)
            if math.dist(centre, p) <= GRID + 1e-9 and component[r, c]:
                return True
    return False


def _polygon_gap(a: tuple[tuple[float, float], ...], b: tuple[tuple[float, float], ...]) -> float:
    """Distance between two non-overlapping polygons (0 if they touch)."""

    def edges(poly: tuple[tuple[float, float], ...]) -> np.ndarray:
        return np.array(
            [(*poly[i], *poly[(i + 1) % len(poly)]) for i in range(len(poly))], dtype=float
        )

    d1 = _distance_to_segments(np.array(a, dtype=float), edges(b)).min()
    d2 = _distance_to_segments(np.array(b, dtype=float), edges(a)).min()
    return float(min(d1, d2))


# --------------------------------------------------------------------------- loading


def test_bazaar_loads_with_the_expected_size(bazaar: MarketMap) -> None:
    assert bazaar.name == "bazaar"
    assert (bazaar.width, bazaar.height) == (40.0, 30.0)
    assert 20 <= len(bazaar.shops) <= 30
    assert 3 <= len(bazaar.gates) <= 4
    assert len(bazaar.stalls) >= 20
    assert len(bazaar.walls) >= 4
    assert "bazaar" in available_maps()
    assert len({shop.name for shop in bazaar.shops}) == len(bazaar.shops)
    crossing = math.dist(bazaar.robot_start, bazaar.robot_goal)
    assert 30.0 <= crossing <= 38.0
    assert bazaar.robot_start[0] < 5.0 and bazaar.robot_goal[0] > bazaar.width - 5.0


def test_load_by_name_by_path_and_round_trip(bazaar: MarketMap, tmp_path: Path) -> None:
    assert load_map() == bazaar
    packaged = Path(__file__).resolve().parents[2] / "sim" / "maps" / "bazaar.json"
    assert load_map(str(packaged)) == bazaar
    assert load_map(packaged) == bazaar
    data = bazaar.to_json()
    assert set(data) == {
        "name",
        "width",
        "height",
        "walls",
        "stalls",
        "shops",
        "gates",
        "robot_start",
        "robot_goal",
    }
    assert json.loads(json.dumps(data)) == data
    assert MarketMap.from_dict(data) == bazaar
    copy_path = tmp_path / "copy.json"
    copy_path.write_text(json.dumps(data))
    assert load_map(str(copy_path)) == bazaar


def test_toml_map_loads(tmp_path: Path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(
        'name = "tiny"\nwidth = 10.0\nheight = 6.0\n'
        "walls = [[[0, 0], [10, 0]], [[10, 0], [10, 6]], [[10, 6], [0, 6]], [[0, 6], [0, 0]]]\n"
        "stalls = [[[4, 2], [6, 2], [6, 4], [4, 4]]]\n"
        'shops = [{name = "Tea", x = 5.0, y = 1.4}]\n'
        "gates = [[0, 3]]\nrobot_start = [1, 3]\nrobot_goal = [9, 3]\n"
    )
    market = load_map(str(path))
    assert market.name == "tiny"
    assert market.shops == (Shop("Tea", 5.0, 1.4),)
    assert market.stalls == (((4.0, 2.0), (6.0, 2.0), (6.0, 4.0), (4.0, 4.0)),)


def test_market_map_is_frozen(bazaar: MarketMap) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        bazaar.name = "other"  # type: ignore[misc]
    assert hash(bazaar) == hash(load_map("bazaar"))


# --------------------------------------------------------------------------- geometry of the bazaar


def test_points_of_interest_are_clear_of_stalls_and_inside_walls(bazaar: MarketMap) -> None:
    named = [(f"shop {s.name}", s.point) for s in bazaar.shops]
    named += [("robot_start", bazaar.robot_start), ("robot_goal", bazaar.robot_goal)]
    points = np.array([p for _, p in named], dtype=float)
    to_stalls = _stall_distance(points, bazaar)
    wall_segs = np.array([(*a, *b) for a, b in bazaar.walls], dtype=float)
    to_walls = _distance_to_segments(points, wall_segs)
    for (label, (x, y)), ds, dw in zip(named, to_stalls, to_walls, strict=True):
        assert ds >= 0.5 - 1e-6, f"{label} is {ds:.2f} m from a stall"
        assert 0.0 < x < bazaar.width and 0.0 < y < bazaar.height, f"{label} is outside"
        assert dw >= 0.5, f"{label} is {dw:.2f} m from a wall"
    # an entrance lies 0.6 m in front of a stall face
    for shop, ds in zip(bazaar.shops, to_stalls[: len(bazaar.shops)], strict=True):
        assert ds == pytest.approx(0.6, abs=0.01), shop.name


def test_gates_are_gaps_in_the_outer_walls(bazaar: MarketMap) -> None:
    wall_segs = np.array([(*a, *b) for a, b in bazaar.walls], dtype=float)
    gates = np.array(bazaar.gates, dtype=float)
    # on the border ...
    for x, y in bazaar.gates:
        assert min(x, y, bazaar.width - x, bazaar.height - y) == pytest.approx(0.0)
    # ... where no wall is: at least 1 m to the nearest wall on either side (>= 2 m gap)
    assert (_distance_to_segments(gates, wall_segs) >= 1.0).all()


def test_stalls_are_within_bounds_and_do_not_overlap(bazaar: MarketMap) -> None:
    for i, poly in enumerate(bazaar.stalls):
        assert len(poly) >= 3
        for x, y in poly:
            assert 0.0 < x < bazaar.width and 0.0 < y < bazaar.height, f"stall {i}"
        vertices = np.array(poly, dtype=float)
        centroid = vertices.mean(axis=0, keepdims=True)
        for j, other in enumerate(bazaar.stalls):
            if i == j:
                continue
            assert not _strictly_inside(vertices, other).any(), f"stalls {i} and {j} overlap"
            assert not _strictly_inside(centroid, other).any(), f"stall {i} inside {j}"


def test_every_aisle_is_at_least_two_metres_wide(bazaar: MarketMap) -> None:
    stalls = bazaar.stalls
    n = len(stalls)
    gaps = np.array([[_polygon_gap(stalls[i], stalls[j]) for j in range(n)] for i in range(n)])
    # stalls that touch (back to back, side by side) form one block
    block = list(range(n))

    def root(i: int) -> int:
        while block[i] != i:
            i = block[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if gaps[i, j] <= 1e-6:
                block[root(i)] = root(j)
    blocks = [root(i) for i in range(n)]
    assert 10 <= len(set(blocks)) < n  # rows of stalls, not a scatter of kiosks
    for i in range(n):
        for j in range(i + 1, n):
            if blocks[i] != blocks[j]:
                assert gaps[i, j] >= MIN_AISLE - 1e-6, (
                    f"stalls {i} and {j} leave an aisle of only {gaps[i, j]:.2f} m"
                )
    wall_segs = np.array([(*a, *b) for a, b in bazaar.walls], dtype=float)
    for i, poly in enumerate(stalls):
        gap = _distance_to_segments(np.array(poly, dtype=float), wall_segs).min()
        assert gap >= MIN_AISLE, f"stall {i} is {gap:.2f} m from a wall"


def test_aisles_connect_start_goal_shops_and_gates(bazaar: MarketMap) -> None:
    free, _ = _free_grid(bazaar, CLEARANCE)
    component = _flood(free, _cell(bazaar.robot_start, free))
    assert component[_cell(bazaar.robot_goal, free)], "robot goal is not reachable"
    for shop in bazaar.shops:
        assert _touches_component(shop.point, component), f"shop {shop.name} is cut off"
    for gate in bazaar.gates:
        assert _touches_component(gate, component), f"gate {gate} is cut off"
    # the aisles form one network: (nearly) all free floor is in the robot's component
    assert component.sum() >= 0.99 * free.sum()


def test_robot_crossing_does_not_rely_on_narrow_gaps(bazaar: MarketMap) -> None:
    # with 0.75 m clearance a 2 m aisle keeps a 0.5 m (2-cell) channel
    free, _ = _free_grid(bazaar, 0.75)
    component = _flood(free, _cell(bazaar.robot_start, free))
    assert component[_cell(bazaar.robot_goal, free)]
    for gate in bazaar.gates:
        assert _touches_component(gate, component), f"gate {gate} is cut off"


# --------------------------------------------------------------------------- validation


def _data(bazaar: MarketMap) -> dict[str, Any]:
    return copy.deepcopy(bazaar.to_json())


def test_unknown_map_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown map 'atlantis'; known maps: .*bazaar"):
        load_map("atlantis")


def test_missing_file_and_bad_json(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="map file not found"):
        load_map(str(tmp_path / "nowhere.json"))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_map(str(bad))


def test_polygon_with_too_few_points(bazaar: MarketMap) -> None:
    data = _data(bazaar)
    data["stalls"][3] = [[10.0, 10.0], [11.0, 10.0]]
    with pytest.raises(ValueError, match=r"stalls\[3\].*2 point\(s\); it needs at least 3"):
        MarketMap.from_dict(data, source="test.json")


def test_points_outside_bounds(bazaar: MarketMap) -> None:
    data = _data(bazaar)
    data["shops"][0]["x"] = 45.0
    with pytest.raises(
        ValueError, match=r"shops\[0\].*outside the map bounds \[0, 40\] x \[0, 30\]"
    ):
        MarketMap.from_dict(data)
    data = _data(bazaar)
    data["stalls"][0][0] = [-1.0, 2.0]
    with pytest.raises(ValueError, match=r"stalls\[0\] corner .* outside"):
        MarketMap.from_dict(data)
    data = _data(bazaar)
    data["robot_goal"] = [41.0, 5.0]
    with pytest.raises(ValueError, match="robot_goal .* outside"):
        MarketMap.from_dict(data)


def test_shop_entrance_inside_a_stall(bazaar: MarketMap) -> None:
    data = _data(bazaar)
    stall = bazaar.stalls[5]
    cx = sum(p[0] for p in stall) / len(stall)
    cy = sum(p[1] for p in stall) / len(stall)
    data["shops"][2].update(x=cx, y=cy)
    name = re.escape(data["shops"][2]["name"])
    with pytest.raises(
        ValueError, match=rf"shops\[2\] \('{name}'\) entrance .* inside stalls\[5\]"
    ):
        MarketMap.from_dict(data)
    data = _data(bazaar)
    data["robot_start"] = [cx, cy]
    with pytest.raises(ValueError, match=r"robot_start .* inside stalls\[5\]"):
        MarketMap.from_dict(data)


def test_schema_errors(bazaar: MarketMap) -> None:
    data = _data(bazaar)
    del data["gates"]
    with pytest.raises(ValueError, match="x.json: missing key"):
        MarketMap.from_dict(data, source="x.json")
    data = _data(bazaar)
    data["walls"][0] = [[0.0, 0.0]]
    with pytest.raises(ValueError, match=r"walls\[0\] must be a segment"):
        MarketMap.from_dict(data)
    data = _data(bazaar)
    data["shops"][1]["name"] = data["shops"][0]["name"]
    with pytest.raises(ValueError, match="used twice"):
        MarketMap.from_dict(data)
    data = _data(bazaar)
    data["width"] = "wide"
    with pytest.raises(ValueError, match="width must be a number"):
        MarketMap.from_dict(data)
    data = _data(bazaar)
    data["stalls"][0] = [[10.0, 10.0], [11.0, 10.0], [12.0, 10.0]]
    with pytest.raises(ValueError, match="zero area"):
        MarketMap.from_dict(data)

"""Occupancy grid, Dijkstra distance fields and D* Lite (sim/navigation.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.navigation import (
    DStarLite,
    OccupancyGrid,
    descent_direction,
    descent_directions,
    dijkstra_path_cost,
    distance_field,
    distance_fields_for,
)

Cell = tuple[int, int]
RES = 0.25
ROOM = [
    ((0.0, 0.0), (20.0, 0.0)),
    ((20.0, 0.0), (20.0, 15.0)),
    ((20.0, 15.0), (0.0, 15.0)),
    ((0.0, 15.0), (0.0, 0.0)),
]


def random_grid(
    rng: np.random.Generator, nx: int = 40, ny: int = 30, p: float = 0.2
) -> OccupancyGrid:
    return OccupancyGrid(rng.random((nx, ny)) < p, RES)


def free_cells(grid: OccupancyGrid, rng: np.random.Generator, n: int) -> list[Cell]:
    free = np.argwhere(~grid.blocked)
    return [(int(free[k][0]), int(free[k][1])) for k in rng.choice(len(free), n, replace=False)]


def path_edge_cost(path: list[Cell], costs: np.ndarray) -> float:
    total = 0.0
    for a, b in zip(path, path[1:], strict=False):
        total += math.hypot(a[0] - b[0], a[1] - b[1]) * RES * (1.0 + costs[b])
    return total


def assert_valid_path(
    grid: OccupancyGrid, path: list[Cell], start: Cell, goal: Cell, costs: np.ndarray
) -> None:
    assert path[0] == start and path[-1] == goal
    for a, b in zip(path, path[1:], strict=False):
        assert max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1  # adjacent, no repeats
        assert grid.free(*b) and math.isfinite(costs[b])
        if a[0] != b[0] and a[1] != b[1]:  # a diagonal never cuts a blocked corner
            assert grid.free(a[0], b[1]) and grid.free(b[0], a[1])
    assert len(set(path)) == len(path)


def random_changes(grid: OccupancyGrid, rng: np.random.Generator, n: int) -> dict[Cell, float]:
    values = [0.0, 0.5, 3.0, 1e6, math.inf]  # cleared, cheap, dear, "blocked" two ways
    return {c: float(values[int(rng.integers(len(values)))]) for c in free_cells(grid, rng, n)}


# -- OccupancyGrid -----------------------------------------------------------------------


def test_from_geometry_blocks_inflated_stall_and_walls() -> None:
    stall = [(4.0, 3.0), (6.0, 3.0), (6.0, 5.0), (4.0, 5.0)]
    wall = ((8.0, 1.0), (8.0, 7.0))
    grid = OccupancyGrid.from_geometry(10.0, 8.0, [wall], [stall], resolution=RES, inflation=0.25)
    assert grid.shape == (40, 32)
    # Stall: centres 3.875 .. 6.125 on both axes (a corner centre is 0.177 m from the
    # corner), i.e. cells 15..24 -> exactly 10 x 10 cells.
    stall_part = grid.blocked[:30]
    ii, jj = np.nonzero(stall_part)
    assert stall_part.sum() == 100
    assert (ii.min(), ii.max(), jj.min(), jj.max()) == (15, 24, 11, 20)
    # Wall at x = 8 from y = 1 to 7: centres 7.875 and 8.125, y from 0.875 to 7.125.
    wall_part = grid.blocked[30:]
    ii, jj = np.nonzero(wall_part)
    assert set((ii + 30).tolist()) == {31, 32}
    assert (jj.min(), jj.max()) == (3, 28)
    assert wall_part.sum() == 2 * 26
    assert not grid.free(20, 15) and grid.free(14, 15) and grid.free(20, 21)


def test_from_geometry_matches_brute_force_on_a_triangle() -> None:
    tri = [(2.0, 1.0), (7.3, 2.2), (3.1, 6.4)]
    grid = OccupancyGrid.from_geometry(9.0, 7.5, [((0.5, 7.0), (8.5, 6.0))], [tri], RES, 0.3)

    def seg_dist(px: float, py: float, a: tuple[float, float], b: tuple[float, float]) -> float:
        dx, dy = b[0] - a[0], b[1] - a[1]
        t = max(0.0, min(1.0, ((px - a[0]) * dx + (py - a[1]) * dy) / (dx * dx + dy * dy)))
        return math.hypot(px - a[0] - t * dx, py - a[1] - t * dy)

    def inside(px: float, py: float) -> bool:
        signs = []
        for a, b in zip(tri, tri[1:] + tri[:1], strict=True):
            signs.append((b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0]) > 0)
        return all(signs) or not any(signs)

    expect = np.zeros(grid.shape, dtype=bool)
    for i in range(grid.nx):
        for j in range(grid.ny):
            x, y = grid.centre(i, j)
            edges = [((0.5, 7.0), (8.5, 6.0)), *zip(tri, tri[1:] + tri[:1], strict=True)]
            expect[i, j] = inside(x, y) or min(seg_dist(x, y, a, b) for a, b in edges) <= 0.3
    assert np.array_equal(grid.blocked, expect)
    assert 150 < expect.sum() < 600


def test_cells_centres_and_nearest_free() -> None:
    blocked = np.zeros((8, 6), dtype=bool)
    blocked[2:5, 1:4] = True
    grid = OccupancyGrid(blocked, RES)
    assert grid.cell_of(0.3, 0.6) == (1, 2)
    assert grid.cell_of(-3.0, 99.0) == (0, 5)  # clamped
    assert grid.centre(1, 2) == (0.375, 0.625)
    assert grid.cell_of(*grid.centre(7, 5)) == (7, 5)
    assert grid.free(0, 0) and not grid.free(3, 2) and not grid.free(8, 0) and not grid.free(-1, 0)
    assert grid.nearest_free(3, 2) in {(1, 2), (5, 2), (3, 0), (3, 4)}
    assert grid.nearest_free(0, 0) == (0, 0)
    with pytest.raises(ValueError):
        OccupancyGrid(np.ones((3, 3), dtype=bool)).nearest_free(1, 1)


# -- D* Lite against Dijkstra ------------------------------------------------------------


def test_fresh_dstar_equals_dijkstra_on_random_grids() -> None:
    reachable = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        grid = random_grid(rng)
        start, goal = free_cells(grid, rng, 2)
        planner = DStarLite(grid, start, goal)
        planner.compute_shortest_path()
        expected = dijkstra_path_cost(grid, None, start, goal)
        if math.isinf(expected):
            assert math.isinf(planner.path_cost()) and planner.path() == []
            continue
        reachable += 1
        assert planner.path_cost() == pytest.approx(expected, rel=1e-12)
        path = planner.path()
        assert_valid_path(grid, path, start, goal, np.zeros(grid.shape))
        assert path_edge_cost(path, np.zeros(grid.shape)) == pytest.approx(expected, rel=1e-12)
    assert reachable >= 30


def test_repaired_dstar_equals_dijkstra_after_changes_and_moves() -> None:
    checked = 0
    for seed in range(40):
        rng = np.random.default_rng(1000 + seed)
        grid = random_grid(rng)
        start, goal = free_cells(grid, rng, 2)
        planner = DStarLite(grid, start, goal)
        planner.compute_shortest_path()
        costs = np.zeros(grid.shape)
        for _ in range(6):
            changes = random_changes(grid, rng, int(rng.integers(1, 40)))
            for cell, value in changes.items():
                costs[cell] = value
            planner.set_cell_costs(changes)
            path = planner.path()
            if len(path) > 1:  # walk a few cells along the plan, or jump elsewhere
                start = path[min(int(rng.integers(1, 4)), len(path) - 1)]
            if rng.random() < 0.2:
                start = free_cells(grid, rng, 1)[0]
            planner.move_start(start)
            planner.compute_shortest_path()
            expected = dijkstra_path_cost(grid, costs, start, goal)
            assert planner.path_cost() == pytest.approx(expected, rel=1e-9)
            path = planner.path()
            if math.isinf(expected):
                assert path == []
            else:
                checked += 1
                assert_valid_path(grid, path, start, goal, costs)
                assert path_edge_cost(path, costs) == pytest.approx(expected, rel=1e-9)
        assert np.array_equal(planner.costs, costs)
    assert checked >= 150


def test_moving_start_alone_keeps_costs_exact() -> None:
    rng = np.random.default_rng(5)
    grid = random_grid(rng, 60, 45, 0.15)
    start, goal = free_cells(grid, rng, 2)
    planner = DStarLite(grid, start, goal)
    for _ in range(15):
        planner.move_start(start)
        assert planner.path_cost() == pytest.approx(
            dijkstra_path_cost(grid, None, start, goal), rel=1e-12
        )
        start = free_cells(grid, rng, 1)[0]


def _repair_vs_fresh(seed: int, pedestrian_on_path: bool) -> tuple[int, int]:
    """Expansions of the repairs and of fresh searches over 3 replans of one random grid."""
    rng = np.random.default_rng(seed)
    grid = random_grid(rng, 40, 30, 0.2)
    start, goal = free_cells(grid, rng, 2)
    planner = DStarLite(grid, start, goal)
    if len(planner.path()) < 12:
        return 0, 0
    costs = np.zeros(grid.shape)
    repaired = fresh = 0
    for _ in range(3):
        path = planner.path()
        if pedestrian_on_path:  # someone steps onto the plan 4 cells ahead
            i, j = path[4]
            cells = [(a, b) for a in (i - 1, i, i + 1) for b in (j, j + 1) if grid.free(a, b)]
        else:  # a handful of cells anywhere get dearer
            cells = free_cells(grid, rng, 4)
        changes = dict.fromkeys(cells, 3.0)
        for cell, value in changes.items():
            costs[cell] = value
        planner.move_start(path[1])  # the robot moved one cell
        planner.set_cell_costs(changes)
        planner.reset_expansions()
        planner.compute_shortest_path()
        repaired += planner.expansions
        scratch = DStarLite(grid, path[1], goal)
        scratch.update_costs(costs)
        scratch.compute_shortest_path()
        fresh += scratch.expansions
        assert planner.path_cost() == pytest.approx(scratch.path_cost(), rel=1e-9)
    return repaired, fresh


def test_repair_expands_far_fewer_vertices_than_a_fresh_search() -> None:
    repaired, fresh = map(
        sum, zip(*(_repair_vs_fresh(3000 + s, False) for s in range(30)), strict=True)
    )
    assert fresh > 3000
    assert repaired < 0.25 * fresh, (repaired, fresh)  # measured ~9 %
    # The worst small change, a pedestrian right on the plan next to the robot on a
    # maze-like 40 x 30 grid, still saves most of the work (measured ~30 %).
    repaired, fresh = map(
        sum, zip(*(_repair_vs_fresh(2000 + s, True) for s in range(20)), strict=True)
    )
    assert fresh > 3000
    assert repaired < 0.5 * fresh, (repaired, fresh)


def test_unreachable_goal_then_reachable_again() -> None:
    blocked = np.zeros((20, 12), dtype=bool)
    blocked[10, :] = True
    blocked[10, 6] = False  # a single door
    grid = OccupancyGrid(blocked, RES)
    planner = DStarLite(grid, (2, 2), (17, 9))
    assert planner.path_cost() == pytest.approx(dijkstra_path_cost(grid, None, (2, 2), (17, 9)))
    planner.set_cell_costs({(10, 6): math.inf})  # close the door
    assert planner.path() == [] and math.isinf(planner.path_cost())
    planner.move_start((3, 3))
    planner.set_cell_costs({(10, 6): 1.5})
    costs = np.zeros(grid.shape)
    costs[10, 6] = 1.5
    assert planner.path_cost() == pytest.approx(dijkstra_path_cost(grid, costs, (3, 3), (17, 9)))
    assert (10, 6) in planner.path()
    walled = blocked.copy()
    walled[10, 6] = True
    cut = DStarLite(OccupancyGrid(walled, RES), (2, 2), (17, 9))
    assert cut.path() == [] and math.isinf(cut.path_cost())


def test_start_at_goal_and_api_details() -> None:
    grid = OccupancyGrid(np.zeros((6, 5), dtype=bool), RES)
    planner = DStarLite(grid, (3, 3), (3, 3))
    assert planner.path() == [(3, 3)] and planner.path_cost() == 0.0
    planner.move_start((0, 0))
    assert planner.path_cost() == pytest.approx(RES * 3 * math.sqrt(2))
    assert planner.path() == [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert planner.path(max_len=2) == [(0, 0), (1, 1)]
    assert planner.start == (0, 0) and planner.goal == (3, 3)
    for bad in (-1.0, math.nan):
        with pytest.raises(ValueError):
            planner.set_cell_costs({(2, 2): 1.0, (1, 1): bad})
    assert not planner.costs.any()  # nothing applied from a rejected batch
    with pytest.raises(ValueError):
        planner.move_start((6, 0))
    new = np.zeros(grid.shape)
    new[1, 1] = new[2, 2] = 5.0
    assert planner.update_costs(new) == 2
    assert planner.update_costs(new) == 0
    assert planner.path_cost() == pytest.approx(dijkstra_path_cost(grid, new, (0, 0), (3, 3)))
    assert (1, 1) not in planner.path()


# -- distance fields ---------------------------------------------------------------------


def test_distance_field_equals_dijkstra() -> None:
    rng = np.random.default_rng(11)
    grid = random_grid(rng, 30, 24, 0.2)
    extra = np.where(rng.random(grid.shape) < 0.2, rng.uniform(0.0, 4.0, grid.shape), 0.0)
    goal = free_cells(grid, rng, 1)[0]
    for costs in (None, extra):
        field = distance_field(grid, grid.centre(*goal), costs)
        assert field.shape == grid.shape and field[goal] == 0.0
        assert np.isinf(field[grid.blocked]).all()
        for cell in free_cells(grid, rng, 40):
            assert field[cell] == pytest.approx(
                dijkstra_path_cost(grid, costs, cell, goal), rel=1e-12
            )
    goals = [grid.centre(*c) for c in free_cells(grid, rng, 3)]
    stack = distance_fields_for(grid, goals)
    assert stack.shape == (3, *grid.shape)
    assert np.array_equal(stack[1], distance_field(grid, goals[1]))


def test_descent_direction_points_at_the_goal_in_an_open_room() -> None:
    grid = OccupancyGrid.from_geometry(20.0, 15.0, ROOM, [], RES, 0.25)
    goal = (14.0, 9.0)
    field = distance_field(grid, goal)
    rng = np.random.default_rng(3)
    errors = []
    for x, y in rng.uniform((0.5, 0.5), (19.5, 14.5), size=(2000, 2)):
        to_goal = np.array(goal) - (x, y)
        if np.hypot(*to_goal) < 1.0:
            continue
        d = np.array(descent_direction(field, grid, x, y))
        assert np.hypot(*d) == pytest.approx(1.0)
        errors.append(math.degrees(math.acos(np.clip(d @ to_goal / np.hypot(*to_goal), -1, 1))))
    assert max(errors) < 60.0 and np.mean(errors) < 20.0
    # Walking down the field goes almost straight to the goal.
    for x, y in [(2.0, 2.0), (18.5, 1.0), (1.0, 13.5), (10.0, 12.0)]:
        pos, walked = np.array([x, y]), 0.0
        while np.hypot(*(pos - goal)) > 0.2 and walked < 60.0:
            pos += 0.05 * np.array(descent_direction(field, grid, *pos))
            walked += 0.05
        assert np.hypot(*(pos - goal)) <= 0.2
        assert walked < 1.06 * np.hypot(x - goal[0], y - goal[1])
    gx, gy = grid.centre(*grid.cell_of(*goal))
    assert descent_direction(field, grid, gx, gy) == (0.0, 0.0)


def test_walking_down_the_field_goes_around_a_stall() -> None:
    stall = [(8.0, 3.0), (11.0, 3.0), (11.0, 12.0), (8.0, 12.0)]
    grid = OccupancyGrid.from_geometry(20.0, 15.0, ROOM, [stall], RES, 0.3)
    field = distance_field(grid, (16.0, 7.5))
    pos = np.array([3.0, 7.5])
    for _ in range(600):
        if np.hypot(*(pos - (16.0, 7.5))) <= 0.2:
            break
        pos += 0.05 * np.array(descent_direction(field, grid, *pos))
        assert not (7.9 < pos[0] < 11.1 and 2.9 < pos[1] < 12.1)  # never into the stall
    assert np.hypot(*(pos - (16.0, 7.5))) <= 0.2


def test_vectorised_descent_matches_scalar() -> None:
    rng = np.random.default_rng(8)
    grid = random_grid(rng, 30, 20, 0.25)
    goals = [grid.centre(*c) for c in free_cells(grid, rng, 4)]
    fields = distance_fields_for(grid, goals)
    xy = rng.uniform((-0.5, -0.5), (grid.width + 0.5, grid.height + 0.5), size=(500, 2))
    which = rng.integers(0, 4, size=500)
    xy[:4] = [grid.centre(*grid.cell_of(*g)) for g in goals]  # at the goals: zero vectors
    which[:4] = np.arange(4)
    many = descent_directions(fields, grid, which, xy)
    one = [descent_direction(fields[k], grid, x, y) for k, (x, y) in zip(which, xy, strict=True)]
    assert np.array_equal(many, np.array(one))
    assert (np.abs(many[:4]) == 0).all()
    assert np.hypot(many[:, 0], many[:, 1]).max() == pytest.approx(1.0)

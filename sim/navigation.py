"""Navigation on the static map: grid, Dijkstra distance fields, D* Lite (DESIGN §2.2).

Pedestrians walk down a shared distance field per shop (one Dijkstra each, O(1) per
walker per step); the robot plans with :class:`DStarLite` and repairs its plan as the
crowd changes the cells' extra costs.  The grid and the D* Lite search live in
:mod:`sim.grid` and :mod:`sim.dstar_lite`; everything is re-exported here.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np

from sim.dstar_lite import DStarLite
from sim.grid import (
    INF,
    OFFSETS,
    UNIT_LENGTHS,
    XY,
    Cell,
    OccupancyGrid,
    cell_multipliers,
    dijkstra_path_cost,
    edge_cost,
)

__all__ = [
    "OFFSETS",
    "XY",
    "Cell",
    "DStarLite",
    "OccupancyGrid",
    "cell_multipliers",
    "descent_direction",
    "descent_directions",
    "dijkstra_path_cost",
    "distance_field",
    "distance_fields_for",
    "edge_cost",
]

_STEPS = np.array(OFFSETS, dtype=np.int64)


def distance_field(
    grid: OccupancyGrid, goal_xy: XY, extra_cost: np.ndarray | None = None
) -> np.ndarray:
    """Cost-to-go to the goal from every cell (Dijkstra backward from the goal's cell).

    A blocked goal cell is replaced by its nearest free cell; ``inf`` marks cells that
    cannot reach it (blocked cells included).
    """
    goal = grid.nearest_free(*grid.cell_of(*goal_xy))
    mult = cell_multipliers(grid, extra_cost).ravel().tolist()
    nbrs = grid.neighbours
    dist = [INF] * (grid.nx * grid.ny)
    g0 = grid.flat(goal)
    dist[g0] = 0.0
    heap = [(0.0, g0)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        mu = mult[u]  # every predecessor p pays the move onto u: edge_cost(ln, mu)
        for p, ln in nbrs[u]:
            nd = ln * mu + d
            if nd < dist[p]:
                dist[p] = nd
                heapq.heappush(heap, (nd, p))
    return np.array(dist).reshape(grid.shape)


def distance_fields_for(
    grid: OccupancyGrid, goals: Sequence[XY], extra_cost: np.ndarray | None = None
) -> np.ndarray:
    """One :func:`distance_field` per goal, stacked: shape ``(len(goals), nx, ny)``."""
    if not goals:
        return np.zeros((0, *grid.shape))
    return np.stack([distance_field(grid, g, extra_cost) for g in goals])


def _steepest(field: np.ndarray, grid: OccupancyGrid, s: int) -> int:
    """The neighbour of flat cell ``s`` with the steepest descent of ``field`` (or ``s``).

    From a cell with a finite value: the legal move maximising drop per metre (> 0).
    From a blocked or unreachable cell: the in-bounds neighbour with the least finite value.
    """
    fs = float(field[s])
    best = s
    if fs < INF:
        best_slope = 0.0
        for v, ln in grid.neighbours[s]:
            slope = (fs - float(field[v])) / ln
            if slope > best_slope:
                best, best_slope = v, slope
        return best
    i, j = divmod(s, grid.ny)
    best_value = INF
    for di, dj in OFFSETS:
        if grid.in_bounds(i + di, j + dj):
            v = (i + di) * grid.ny + j + dj
            fv = float(field[v])
            if fv < best_value:
                best, best_value = v, fv
    return best


def descent_direction(field: np.ndarray, grid: OccupancyGrid, x: float, y: float) -> XY:
    """Unit vector from ``(x, y)`` down ``field`` (O(1)); ``(0, 0)`` at the goal or if stuck.

    It aims at the centre of the cell two steepest-descent steps ahead, which smooths
    the 8 grid directions and pulls the walker back to cell centres (away from walls).
    """
    flat = field.reshape(-1)
    i, j = grid.cell_of(x, y)
    target = _steepest(flat, grid, _steepest(flat, grid, i * grid.ny + j))
    cx, cy = grid.centre(*divmod(target, grid.ny))
    dx, dy = cx - x, cy - y
    norm = math.sqrt(dx * dx + dy * dy)  # not hypot: bit-equal to descent_directions
    if norm < 1e-9 or not flat[target] < INF:
        return (0.0, 0.0)
    return (dx / norm, dy / norm)


def _steepest_many(
    fields: np.ndarray, grid: OccupancyGrid, which: np.ndarray, s: np.ndarray
) -> np.ndarray:
    """Vectorised :func:`_steepest`: ``fields`` is (K, nx*ny), one field index per cell."""
    ny = grid.ny
    ci, cj = s // ny, s % ny
    ni = ci[:, None] + _STEPS[None, :, 0]
    nj = cj[:, None] + _STEPS[None, :, 1]
    inb = (ni >= 0) & (ni < grid.nx) & (nj >= 0) & (nj < ny)
    nv = np.where(inb, ni, 0) * ny + np.where(inb, nj, 0)
    fn = np.where(inb, fields[which[:, None], nv], INF)
    fs = fields[which, s]
    finite = fs < INF
    with np.errstate(invalid="ignore"):
        slope = (fs[:, None] - fn) / (UNIT_LENGTHS * grid.resolution)[None, :]
    legal = grid.move_ok.reshape(-1, len(OFFSETS))[s] & (slope > 0.0)
    slope = np.where(legal, slope, -INF)
    by_slope = np.argmax(slope, axis=1)
    by_value = np.argmin(fn, axis=1)
    k = np.where(finite, by_slope, by_value)
    rows = np.arange(len(s))
    has = np.where(finite, legal.any(axis=1), fn[rows, by_value] < INF)
    return np.where(has, nv[rows, k], s)


def descent_directions(
    fields: np.ndarray, grid: OccupancyGrid, which: np.ndarray | Sequence[int], xy: np.ndarray
) -> np.ndarray:
    """:func:`descent_direction` for many walkers at once.

    ``fields`` is one field (nx, ny) or a stack (K, nx, ny); ``which[n]`` picks walker n's
    field in the stack; ``xy`` is (n, 2).  Returns (n, 2) unit vectors (zero rows where
    :func:`descent_direction` returns ``(0, 0)``), equal to the scalar function's.
    """
    stack = fields.reshape(-1, grid.nx * grid.ny)
    pos = np.asarray(xy, dtype=float).reshape(-1, 2)
    idx = np.broadcast_to(np.asarray(which, dtype=np.int64), (len(pos),))
    res = grid.resolution
    ci = np.clip(np.floor(pos[:, 0] / res).astype(np.int64), 0, grid.nx - 1)
    cj = np.clip(np.floor(pos[:, 1] / res).astype(np.int64), 0, grid.ny - 1)
    target = _steepest_many(stack, grid, idx, _steepest_many(stack, grid, idx, ci * grid.ny + cj))
    ti, tj = np.divmod(target, grid.ny)
    delta = np.stack([(ti + 0.5) * res - pos[:, 0], (tj + 0.5) * res - pos[:, 1]], axis=1)
    norm = np.sqrt(delta[:, 0] * delta[:, 0] + delta[:, 1] * delta[:, 1])
    ok = (norm >= 1e-9) & (stack[idx, target] < INF)
    out = np.zeros_like(delta)
    out[ok] = delta[ok] / norm[ok, None]
    return out

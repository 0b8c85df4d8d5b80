"""Occupancy grid of the static map, edge costs, Dijkstra distance fields (DESIGN §2.2).

Cells are ``resolution`` metres square; cell ``(i, j)`` covers
``[i*res, (i+1)*res) x [j*res, (j+1)*res)`` (origin bottom-left, y up) and arrays are
indexed ``[i, j]`` (x index first).  Internally a cell is the flat index ``i * ny + j``.

Moves are 8-connected between free cells; a diagonal move may not cut the corner of a
blocked cell.  A move onto cell ``v`` costs ``length * (1 + cost[v])`` (see
:func:`edge_cost`): the extra cost is paid by the cell entered, ``inf`` is impassable.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np

Cell = tuple[int, int]
XY = tuple[float, float]
Segment = tuple[XY, XY]

SQRT2 = math.sqrt(2.0)
INF = math.inf
# Neighbour offsets (di, dj): the 4 orthogonal moves first, then the diagonals, and
# their lengths in cells (a move's length in metres is UNIT_LENGTHS[k] * resolution).
OFFSETS: tuple[Cell, ...] = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))
UNIT_LENGTHS = np.array([math.hypot(di, dj) for di, dj in OFFSETS])


def edge_cost(length: float, target_multiplier: float) -> float:
    """Cost of a move of ``length`` m onto a cell with multiplier ``1 + extra cost``.

    The searches inline this very expression (``length * multiplier``) in their loops.
    """
    return length * target_multiplier


class OccupancyGrid:
    """Blocked/free cells over a ``width x height`` m map."""

    def __init__(self, blocked: np.ndarray, resolution: float = 0.25) -> None:
        cells = np.array(blocked, dtype=bool)
        if cells.ndim != 2 or cells.size == 0:
            raise ValueError("blocked must be a non-empty 2-D array indexed [i, j]")
        if not resolution > 0:
            raise ValueError("resolution must be positive")
        cells.setflags(write=False)  # the cached adjacency below relies on it
        self.blocked: np.ndarray = cells
        self.resolution = float(resolution)
        self.nx, self.ny = (int(n) for n in cells.shape)
        self.width = self.nx * self.resolution
        self.height = self.ny * self.resolution
        self._neighbours: list[list[tuple[int, float]]] | None = None
        self._move_ok: np.ndarray | None = None

    @classmethod
    def from_geometry(
        cls,
        width: float,
        height: float,
        walls: Sequence[Segment],
        stalls: Sequence[Sequence[XY]],
        resolution: float = 0.25,
        inflation: float = 0.25,
    ) -> OccupancyGrid:
        """Block the cells whose centre is in a stall or within ``inflation`` m of one or a wall."""
        nx = max(1, math.ceil(width / resolution - 1e-9))
        ny = max(1, math.ceil(height / resolution - 1e-9))
        px, py = np.meshgrid(
            (np.arange(nx) + 0.5) * resolution, (np.arange(ny) + 0.5) * resolution, indexing="ij"
        )
        segs: list[tuple[float, float, float, float]] = [
            (float(a[0]), float(a[1]), float(b[0]), float(b[1])) for a, b in walls
        ]
        blocked = np.zeros((nx, ny), dtype=bool)
        for poly in stalls:
            pts = np.asarray(poly, dtype=float).reshape(-1, 2)
            if len(pts) == 0:
                continue
            nxt = np.roll(pts, -1, axis=0)
            segs.extend((p[0], p[1], q[0], q[1]) for p, q in zip(pts, nxt, strict=True))
            blocked |= _inside_polygon(px, py, pts)
        if segs:
            seg_arr = np.array(segs, dtype=float)
            flat_x, flat_y = px.ravel(), py.ravel()
            near = np.zeros(flat_x.shape, dtype=bool)
            for k in range(0, len(seg_arr), 32):  # chunks bound the (cells x segments) memory
                near |= (_segment_distance(flat_x, flat_y, seg_arr[k : k + 32]) <= inflation).any(
                    axis=1
                )
            blocked |= near.reshape(nx, ny)
        return cls(blocked, resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.nx, self.ny)

    def cell_of(self, x: float, y: float) -> Cell:
        """The cell containing ``(x, y)``, clamped to the grid."""
        i = min(max(int(math.floor(x / self.resolution)), 0), self.nx - 1)
        j = min(max(int(math.floor(y / self.resolution)), 0), self.ny - 1)
        return (i, j)

    def centre(self, i: int, j: int) -> XY:
        return ((i + 0.5) * self.resolution, (j + 0.5) * self.resolution)

    def in_bounds(self, i: int, j: int) -> bool:
        return 0 <= i < self.nx and 0 <= j < self.ny

    def free(self, i: int, j: int) -> bool:
        return self.in_bounds(i, j) and not bool(self.blocked[i, j])

    def nearest_free(self, i: int, j: int) -> Cell:
        """The free cell closest (Euclidean, in cells) to ``(i, j)``; itself if free."""
        if self.free(i, j):
            return (i, j)
        fi, fj = np.nonzero(~self.blocked)
        if len(fi) == 0:
            raise ValueError("the grid has no free cell")
        k = int(np.argmin((fi - i) ** 2 + (fj - j) ** 2))
        return (int(fi[k]), int(fj[k]))

    def flat(self, cell: Cell) -> int:
        i, j = cell
        if not self.in_bounds(i, j):
            raise ValueError(f"cell {cell} is outside the {self.nx}x{self.ny} grid")
        return i * self.ny + j

    def unflat(self, s: int) -> Cell:
        return divmod(s, self.ny)

    @property
    def move_ok(self) -> np.ndarray:
        """``[i, j, k]``: the move by ``OFFSETS[k]`` from ``(i, j)`` is legal (free to free)."""
        if self._move_ok is None:
            nx, ny = self.shape
            free = np.zeros((nx + 2, ny + 2), dtype=bool)
            free[1:-1, 1:-1] = ~self.blocked

            def shifted(di: int, dj: int) -> np.ndarray:
                return free[1 + di : nx + 1 + di, 1 + dj : ny + 1 + dj]

            ok = np.zeros((nx, ny, len(OFFSETS)), dtype=bool)
            for k, (di, dj) in enumerate(OFFSETS):
                ok[:, :, k] = shifted(0, 0) & shifted(di, dj)
                if di and dj:  # no corner cutting
                    ok[:, :, k] &= shifted(di, 0) & shifted(0, dj)
            ok.setflags(write=False)
            self._move_ok = ok
        return self._move_ok

    @property
    def neighbours(self) -> list[list[tuple[int, float]]]:
        """Per flat cell, its legal moves as ``(flat neighbour, length in m)``, OFFSETS order.

        Moves are symmetric, so this is both the successor and the predecessor list.
        """
        if self._neighbours is None:
            ok = self.move_ok.reshape(-1, len(OFFSETS))
            cells, ks = np.nonzero(ok)  # row-major: by cell, then in OFFSETS order
            deltas = np.array([di * self.ny + dj for di, dj in OFFSETS])
            pairs = list(
                zip(
                    (cells + deltas[ks]).tolist(),
                    (UNIT_LENGTHS[ks] * self.resolution).tolist(),
                    strict=True,
                )
            )
            ends = np.cumsum(ok.sum(axis=1)).tolist()
            self._neighbours = [pairs[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True)]
        return self._neighbours


def _inside_polygon(px: np.ndarray, py: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Even-odd rule: are the points ``(px, py)`` inside the polygon ``pts`` (k x 2)?"""
    inside = np.zeros(px.shape, dtype=bool)
    for (xi, yi), (xj, yj) in zip(pts, np.roll(pts, -1, axis=0), strict=True):
        if yi == yj:
            continue
        crosses = (yi > py) != (yj > py)
        x_at = xi + (py - yi) * (xj - xi) / (yj - yi)
        inside ^= crosses & (px < x_at)
    return inside


def _segment_distance(px: np.ndarray, py: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distances (n points x m segments) from points to segments ``[x1, y1, x2, y2]``."""
    ax, ay, bx, by = (segs[:, k][None, :] for k in range(4))
    dx, dy = bx - ax, by - ay
    qx, qy = px[:, None] - ax, py[:, None] - ay
    den = dx * dx + dy * dy
    t = np.clip((qx * dx + qy * dy) / np.where(den > 0.0, den, 1.0), 0.0, 1.0)
    return np.hypot(qx - t * dx, qy - t * dy)


def cell_multipliers(grid: OccupancyGrid, costs: np.ndarray | None = None) -> np.ndarray:
    """``1 + extra cost`` per cell, ``inf`` where blocked; checks ``costs`` (>= 0, not NaN)."""
    mult = np.ones(grid.shape)
    if costs is not None:
        extra = np.asarray(costs, dtype=float)
        if extra.shape != grid.shape:
            raise ValueError(f"costs has shape {extra.shape}, the grid {grid.shape}")
        if np.isnan(extra).any() or (extra < 0.0).any():
            raise ValueError("cell costs must be >= 0 (inf = impassable)")
        mult += extra
    mult[grid.blocked] = INF
    return mult


def dijkstra_path_cost(
    grid: OccupancyGrid, costs: np.ndarray | None, start: Cell, goal: Cell
) -> float:
    """Cost of the cheapest path from ``start`` to ``goal``, from scratch (inf if none)."""
    s, t = grid.flat(start), grid.flat(goal)
    if s == t:
        return 0.0
    mult = cell_multipliers(grid, costs).ravel().tolist()
    nbrs = grid.neighbours
    dist = {s: 0.0}
    heap = [(0.0, s)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == t:
            return d
        if d > dist[u]:
            continue
        for v, ln in nbrs[u]:
            nd = d + edge_cost(ln, mult[v])
            if nd < dist.get(v, INF):
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return INF

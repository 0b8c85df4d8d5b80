"""D* Lite (Koenig & Likhachev 2002), the optimised version of the paper's Figure 4.

The search runs backward from the goal: ``g(s)`` and ``rhs(s)`` estimate the cost from
``s`` to the goal, ``rhs(s) = min over successors s' of c(s, s') + g(s')``.  Keys are
``(min(g, rhs) + h(start, s) + k_m, min(g, rhs))`` with the octile heuristic; the
priority queue is a heap with lazy deletion (``_open`` maps each queued vertex to its
current key, heap entries that disagree with it are stale).  When the start moves,
``k_m += h(last, start)``; when a cell's extra cost changes, the edges *into* it change,
so its predecessors are updated with the optimised rules of Figure 4.  The
optimised termination test (``rhs(start) > g(start)``) goes with those rules only; at
termination ``rhs(start)`` is the cost of the start (it may be overconsistent).

Graph, costs and moves are :mod:`sim.grid`'s: 8-connected, no corner cutting, a move of
length ``ln`` onto cell ``v`` costs ``ln * (1 + cost[v])`` (``edge_cost``).
"""

from __future__ import annotations

import heapq
from collections.abc import Mapping

import numpy as np

from sim.grid import INF, SQRT2, Cell, OccupancyGrid, cell_multipliers

Key = tuple[float, float]

# The heuristic is the octile distance shrunk by this relative margin.  On a grid many
# keys tie exactly in real numbers (g(s) + h(start, s) = g(start) all along a shortest
# path), and their float values then differ by a few ulps either way: a vertex that must
# be expanded before the start could compare a hair above the start's key and the
# search would stop early.  Shrinking h makes those keys smaller than the start's by at
# least HEURISTIC_MARGIN * resolution, far above rounding errors (for costs below ~1e8).
HEURISTIC_MARGIN = 1e-5


class DStarLite:
    """Incremental shortest path from a moving start to a fixed goal on an OccupancyGrid."""

    def __init__(self, grid: OccupancyGrid, start: Cell, goal: Cell) -> None:
        self.grid = grid
        n = grid.nx * grid.ny
        self._nbrs = grid.neighbours
        self._costs = np.zeros(grid.shape)
        self._mult: list[float] = cell_multipliers(grid).ravel().tolist()
        self._col = [s // grid.ny for s in range(n)]
        self._row = [s % grid.ny for s in range(n)]
        self._hscale = grid.resolution * (1.0 - HEURISTIC_MARGIN)
        self._g = [INF] * n
        self._rhs = [INF] * n
        self._open: dict[int, Key] = {}
        self._heap: list[tuple[float, float, int]] = []
        self._km = 0.0
        self._start = grid.flat(start)
        self._last = self._start
        self._sx, self._sy = self._col[self._start], self._row[self._start]
        self._goal = grid.flat(goal)
        self._dirty = True
        self.expansions = 0
        self._rhs[self._goal] = 0.0
        self._push(self._goal, self._key(self._goal))

    # -- public API --------------------------------------------------------------------

    @property
    def start(self) -> Cell:
        return self.grid.unflat(self._start)

    @property
    def goal(self) -> Cell:
        return self.grid.unflat(self._goal)

    @property
    def costs(self) -> np.ndarray:
        """A copy of the current extra traversal cost per cell."""
        return self._costs.copy()

    def reset_expansions(self) -> None:
        self.expansions = 0

    def move_start(self, new_start: Cell) -> None:
        """The robot is now at ``new_start``: ``k_m += h(last, new)``."""
        s = self.grid.flat(new_start)
        if s == self._start:
            return
        self._km += self._h(self._last, s)
        self._last = self._start = s
        self._sx, self._sy = self._col[s], self._row[s]
        self._dirty = True

    def set_cell_costs(self, changes: Mapping[Cell, float]) -> None:
        """Set the extra traversal cost (>= 0, inf = impassable) of some cells.

        Only the predecessors of the changed cells (their neighbours) are updated; call
        :meth:`compute_shortest_path` afterwards (``path``/``path_cost`` do it if needed).
        Statically blocked cells stay impassable whatever their cost.
        """
        todo = [(self.grid.flat(cell), float(cost)) for cell, cost in changes.items()]
        if any(not c >= 0.0 for _, c in todo):  # validated before anything changes
            raise ValueError("cell costs must be >= 0 (inf = impassable), not NaN")
        g, rhs, mult, nbrs, goal = self._g, self._rhs, self._mult, self._nbrs, self._goal
        costs, blocked = self._costs.reshape(-1), self.grid.blocked.reshape(-1)
        for v, c in todo:
            costs[v] = c
            old = mult[v]
            new = INF if blocked[v] else 1.0 + c
            if new == old:
                continue
            mult[v] = new
            self._dirty = True
            gv = g[v]
            if gv == INF:  # c + g(v) is inf before and after: no rhs can change
                continue
            for u, ln in nbrs[v]:  # the edge u -> v changed from ln * old to ln * new
                if u != goal:
                    c_old, c_new = ln * old, ln * new
                    if c_old > c_new:
                        cand = c_new + gv
                        if cand < rhs[u]:
                            rhs[u] = cand
                    elif rhs[u] == c_old + gv:
                        rhs[u] = self._best_rhs(u)
                self._update_vertex(u)

    def update_costs(self, costs: np.ndarray) -> int:
        """Diff a full (nx, ny) extra-cost array against the current one, apply the changes.

        Returns the number of cells that changed.
        """
        new = np.asarray(costs, dtype=float)
        if new.shape != self.grid.shape:
            raise ValueError(f"costs has shape {new.shape}, the grid {self.grid.shape}")
        ci, cj = np.nonzero(new != self._costs)
        self.set_cell_costs(
            {(int(i), int(j)): float(new[i, j]) for i, j in zip(ci, cj, strict=True)}
        )
        return len(ci)

    def compute_shortest_path(self) -> None:
        g, rhs, nbrs, mult = self._g, self._rhs, self._nbrs, self._mult
        heap, open_, goal, start = self._heap, self._open, self._goal, self._start
        update = self._update_vertex
        key = self._key
        pop, replace = heapq.heappop, heapq.heapreplace
        while True:
            while heap:  # drop stale entries so that heap[0] is the true top
                k1, k2, u = heap[0]
                if open_.get(u) == (k1, k2):
                    break
                pop(heap)
            top = (heap[0][0], heap[0][1]) if heap else (INF, INF)
            if not (top < key(start) or rhs[start] > g[start]) or not heap:
                break
            u = heap[0][2]
            k_new = key(u)
            if top < k_new:
                open_[u] = k_new
                replace(heap, (k_new[0], k_new[1], u))
                continue
            self.expansions += 1
            gu, ru = g[u], rhs[u]
            mu = mult[u]
            if gu > ru:  # overconsistent: settle u, relax its predecessors
                g[u] = ru
                del open_[u]
                pop(heap)
                for p, ln in nbrs[u]:
                    if p != goal:
                        cand = ln * mu + ru
                        if cand < rhs[p]:
                            rhs[p] = cand
                    update(p)
            else:  # underconsistent: raise u, re-derive whoever relied on it
                g[u] = INF
                for p, ln in nbrs[u]:
                    if p != goal and rhs[p] == ln * mu + gu:
                        rhs[p] = self._best_rhs(p)
                    update(p)
                update(u)
        self._dirty = False
        if len(heap) > 2 * len(open_) + 4096:  # too many stale entries: rebuild
            self._heap = [(k[0], k[1], s) for s, k in open_.items()]
            heapq.heapify(self._heap)

    def path_cost(self) -> float:
        """Cost from the start to the goal (inf if unreachable)."""
        if self._dirty:
            self.compute_shortest_path()
        return self._rhs[self._start]

    def path(self, max_len: int | None = None) -> list[Cell]:
        """Cells from the start to the goal (at most ``max_len``), ``[]`` if unreachable.

        Greedy descent: from each cell, the successor minimising ``c(s, s') + g(s')``.
        """
        if self._dirty:
            self.compute_shortest_path()
        s, goal = self._start, self._goal
        if self._rhs[s] == INF:
            return []
        limit = len(self._g) if max_len is None else max_len
        g, mult, nbrs = self._g, self._mult, self._nbrs
        out = [s]
        seen = {s}
        while s != goal and len(out) < limit:
            best, best_cost = -1, INF
            for v, ln in nbrs[s]:
                c = ln * mult[v] + g[v]
                if c < best_cost:
                    best, best_cost = v, c
            if best < 0 or best in seen:  # cannot happen after compute_shortest_path
                raise RuntimeError("D* Lite path extraction found no descent")
            seen.add(best)
            out.append(best)
            s = best
        unflat = self.grid.unflat
        return [unflat(c) for c in out[:limit]]

    # -- internals ---------------------------------------------------------------------

    def _h(self, a: int, b: int) -> float:
        """Octile distance in metres, shrunk (consistent: every multiplier is >= 1)."""
        dx = abs(self._col[a] - self._col[b])
        dy = abs(self._row[a] - self._row[b])
        return self._hscale * (dx + dy + (SQRT2 - 2.0) * min(dx, dy))

    def _key(self, s: int) -> Key:
        g, r = self._g[s], self._rhs[s]
        m = g if g < r else r
        dx = abs(self._col[s] - self._sx)
        dy = abs(self._row[s] - self._sy)
        h = self._hscale * (dx + dy + (SQRT2 - 2.0) * (dx if dx < dy else dy))
        return (m + h + self._km, m)

    def _best_rhs(self, s: int) -> float:
        g, mult = self._g, self._mult
        best = INF
        for v, ln in self._nbrs[s]:
            c = ln * mult[v] + g[v]
            if c < best:
                best = c
        return best

    def _push(self, s: int, k: Key) -> None:
        self._open[s] = k
        heapq.heappush(self._heap, (k[0], k[1], s))

    def _update_vertex(self, s: int) -> None:
        g, r = self._g[s], self._rhs[s]
        if g != r:  # inconsistent: queue it with its current key (inlined _key)
            m = g if g < r else r
            dx = abs(self._col[s] - self._sx)
            dy = abs(self._row[s] - self._sy)
            h = self._hscale * (dx + dy + (SQRT2 - 2.0) * (dx if dx < dy else dy))
            k = (m + h + self._km, m)
            if self._open.get(s) != k:
                self._open[s] = k
                heapq.heappush(self._heap, (k[0], k[1], s))
        elif s in self._open:
            del self._open[s]

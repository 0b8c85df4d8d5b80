"""Shared route guidance for pedestrians: one distance field per destination (DESIGN §2.2).

Fields are computed once per map and grid (vectorised Bellman–Ford sweeps over the whole
grid, all destinations at once) and cached per process; a pedestrian then looks up its
direction in O(1) per step.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

# 8-connected moves (di, dj) and their length in cells.
MOVES: tuple[tuple[int, int, float], ...] = tuple(
    (di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)
)


def _shifted(values: Array, di: int, dj: int, fill: float) -> Array:
    """values[..., i + di, j + dj] aligned at (i, j), ``fill`` outside the grid."""
    out = np.full_like(values, fill)
    w, h = values.shape[-2:]
    src_i = slice(max(di, 0), w + min(di, 0))
    dst_i = slice(max(-di, 0), w + min(-di, 0))
    src_j = slice(max(dj, 0), h + min(dj, 0))
    dst_j = slice(max(-dj, 0), h + min(-dj, 0))
    out[..., dst_i, dst_j] = values[..., src_i, src_j]
    return out


def _slices(w: int, h: int, di: int, dj: int) -> tuple[tuple[slice, slice], tuple[slice, slice]]:
    """Source and destination windows so that dst[i, j] sees src[i + di, j + dj]."""
    src = (slice(max(di, 0), w + min(di, 0)), slice(max(dj, 0), h + min(dj, 0)))
    dst = (slice(max(-di, 0), w + min(-di, 0)), slice(max(-dj, 0), h + min(-dj, 0)))
    return src, dst


def distance_fields(
    blocked: NDArray[np.bool_], goals: list[tuple[int, int]], resolution: float
) -> Array:
    """Shortest 8-connected path length (m) from every cell to each goal cell; inf if cut off.

    Returns an array of shape (len(goals), W, H).
    """
    w, h = blocked.shape
    dist = np.full((len(goals), w, h), np.inf)
    for k, (i, j) in enumerate(goals):
        dist[k, i, j] = 0.0
    goal_index = (np.arange(len(goals)), *np.array(goals, dtype=np.int64).reshape(-1, 2).T)
    best = dist.copy()
    for _ in range(4 * (w + h)):
        for di, dj, length in MOVES:
            src, dst = _slices(w, h, di, dj)
            np.minimum(
                best[(..., *dst)], dist[(..., *src)] + length * resolution, out=best[(..., *dst)]
            )
        best[:, blocked] = np.inf
        best[goal_index] = 0.0
        if np.array_equal(best, dist):
            break
        dist[...] = best
    return dist


ESCAPE_PASSES = 4  # cells into the inflated band around stalls that still point back out
ESCAPE_PENALTY = 10.0  # m added per blocked cell, so the direction always leads out first


def flow_directions(dist: Array) -> NDArray[np.float32]:
    """Unit direction (W, H, 2) from each cell toward its lowest-distance neighbour.

    A pedestrian pressed into the inflated band around a stall (a blocked cell of the
    grid, though its body is outside the stall) is pointed back out to the free cells
    instead of being left without a direction.
    """
    dist = dist.copy()
    for _ in range(ESCAPE_PASSES):
        unknown = ~np.isfinite(dist)
        if not unknown.any():
            break
        reach = np.full(dist.shape, np.inf)
        for di, dj, length in MOVES:
            reach = np.minimum(reach, _shifted(dist, di, dj, np.inf) + length)
        dist[unknown] = reach[unknown] + ESCAPE_PENALTY
    best = np.full(dist.shape, np.inf)
    direction = np.zeros((*dist.shape, 2), dtype=np.float32)
    for di, dj, length in MOVES:
        # Neighbour value minus the step: descending the field along this move.
        cand = _shifted(dist, di, dj, np.inf) + length
        better = cand < best
        best = np.where(better, cand, best)
        direction[better] = (di / length, dj / length)
    direction[~np.isfinite(dist)] = 0.0
    return direction


def smoothed(direction: NDArray[np.float32]) -> NDArray[np.float32]:
    """Directions averaged over 3 x 3 cells and renormalised.

    The grid's eight move directions would make a walker zigzag between 0° and 45°
    cells (and lose about a tenth of its speed re-aiming); the average points along the
    route.
    """
    total = np.zeros_like(direction)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            shifted = [_shifted(direction[..., k].astype(np.float64), di, dj, 0.0) for k in (0, 1)]
            total += np.stack(shifted, -1).astype(np.float32)
    norm = np.hypot(total[..., 0], total[..., 1])
    moving = np.hypot(direction[..., 0], direction[..., 1]) > 0
    result = np.where(
        (moving & (norm > 1e-6))[..., None], total / np.maximum(norm, 1e-6)[..., None], direction
    )
    return result.astype(np.float32)


@lru_cache(maxsize=8)
def cached_flows(
    key: tuple[object, ...],
    blocked_bytes: bytes,
    shape: tuple[int, int],
    goals: tuple[tuple[int, int], ...],
    resolution: float,
) -> tuple[Array, NDArray[np.float32]]:
    """Distance fields and flow directions, computed once per (map, grid, goals) per process."""
    blocked = np.frombuffer(blocked_bytes, dtype=np.bool_).reshape(shape)
    dist = distance_fields(blocked, list(goals), resolution)
    flows = np.stack([smoothed(flow_directions(d)) for d in dist])
    dist.setflags(write=False)
    flows.setflags(write=False)
    return dist, flows

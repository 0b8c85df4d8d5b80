"""Pedestrians' micro-conflicts with each other, vectorised over all pairs (DESIGN §2.5)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sim.config import WorldConfig
from sim.jit import jit
from sim.rollout import heading_at
from sim.strategies import STRATEGIES, nash_p_cooperate, quantal_p_cooperate, status_move
from sim.zones import charge, zone_array, zones_of

Array = NDArray[np.float64]


def sample_times(tau: float, samples: int) -> Array:
    times: Array = tau * np.arange(1, samples + 1) / samples
    return times


def conflicting_pairs(
    pos: Array, intent: Array, heading: Array, active: NDArray[np.bool_], config: WorldConfig
) -> tuple[NDArray[np.int64], NDArray[np.int64], Array]:
    """Pairs (i, j) of active pedestrians whose (D, D) game has a social cost, and its costs.

    Returns the pair indices and their (P, 2, 2, 2) cost tables
    ``[pair, player (0 = i, 1 = j), move of i, move of j]`` (social part only).
    """
    idx = np.nonzero(active)[0]
    if len(idx) < 2:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros((0, 2, 2, 2))
    p = pos[idx]
    dist = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    ii, jj = np.nonzero(np.triu(dist < config.game.crowd_game_radius, k=1))
    if len(ii) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros((0, 2, 2, 2))
    a, b = idx[ii], idx[jj]
    tables = pair_costs(pos[a], pos[b], intent[a], intent[b], heading[a], heading[b], config)
    in_conflict = (tables[:, 0, 1, 1] > 0) | (tables[:, 1, 1, 1] > 0)
    return a[in_conflict], b[in_conflict], tables[in_conflict]


def pair_costs(
    pa: Array, pb: Array, va: Array, vb: Array, ha: Array, hb: Array, config: WorldConfig
) -> Array:
    """Social cost tables of pedestrian pair games by look-ahead (max over samples).

    C is the small adjustment the world then plays: walking on at ``crowd_yield_factor``
    of one's speed; D walking on.  Who enters pays (``sim.zones.charge``).
    """
    f64 = np.float64
    tables: Array = _pair_tables(
        np.ascontiguousarray(pa, dtype=f64),
        np.ascontiguousarray(pb, dtype=f64),
        np.ascontiguousarray(va, dtype=f64),
        np.ascontiguousarray(vb, dtype=f64),
        np.ascontiguousarray(ha, dtype=f64),
        np.ascontiguousarray(hb, dtype=f64),
        sample_times(config.game.tau, config.game.samples),
        float(config.crowd.crowd_yield_factor),
        float(config.crowd.radius),
        zone_array(config.zones),
    )
    return tables


@jit
def _pair_tables(pa, pb, va, vb, ha, hb, times, slow, radius, zone_values):  # type: ignore[no-untyped-def]
    zones = zones_of(zone_values)
    tables = np.zeros((pa.shape[0], 2, 2, 2))
    for p in range(pa.shape[0]):
        for x in range(2):
            for y in range(2):
                ka, kb = 1.0 if x else slow, 1.0 if y else slow
                vax, vay, vbx, vby = va[p, 0] * ka, va[p, 1] * ka, vb[p, 0] * kb, vb[p, 1] * kb
                head_a = heading_at(vax, vay, ha[p])
                head_b = heading_at(vbx, vby, hb[p])
                a_most = b_most = -np.inf
                for t in times:
                    ax, ay = pa[p, 0] + t * vax, pa[p, 1] + t * vay
                    bx, by = pb[p, 0] + t * vbx, pb[p, 1] + t * vby
                    gap = math.hypot(bx - ax, by - ay) - radius - radius
                    b_pays = charge(gap, head_a, vax, vay, bx - ax, by - ay, vbx, vby, zones)
                    a_pays = charge(gap, head_b, vbx, vby, ax - bx, ay - by, vax, vay, zones)
                    a_most, b_most = max(a_most, a_pays), max(b_most, b_pays)
                tables[p, 0, x, y], tables[p, 1, x, y] = a_most, b_most
    return tables


def pedestrian_moves(
    strategy: NDArray[np.int64],
    own: Array,
    other: Array,
    status: Array,
    assertiveness: Array,
    other_status: Array,
    u: Array,
    config: WorldConfig,
) -> NDArray[np.bool_]:
    """True where a pedestrian yields (C) in a pedestrian–pedestrian game.

    ``own``/``other`` are (P, 2, 2) cost tables indexed [other's move, own move], social
    part plus the non-urgent mission cost of standing still for tau.
    """
    cooperate = np.zeros(len(strategy), dtype=bool)
    for k in range(len(strategy)):
        name = STRATEGIES[int(strategy[k])]
        if name == "dove":
            cooperate[k] = True
        elif name == "status":
            cooperate[k] = status_move(status[k], assertiveness[k], other_status[k]) == "C"
        elif name == "nash":
            cooperate[k] = u[k] < nash_p_cooperate(other[k], own[k], 0.5)
        elif name in ("quantal", "fictitious"):
            cooperate[k] = u[k] < quantal_p_cooperate(own[k], 0.5, config.crowd.rationality)
    return cooperate

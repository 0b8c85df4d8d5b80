"""Pedestrians' micro-conflicts with each other, vectorised over all pairs (DESIGN §2.5)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sim.config import WorldConfig
from sim.lookahead import headings
from sim.strategies import STRATEGIES, nash_p_cooperate, quantal_p_cooperate, status_move
from sim.zones import charged_cost, circle_distance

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
    of one's speed; D walking on.  Who enters pays (``sim.zones.charged_cost``).
    """
    zones, r = config.zones, config.crowd.radius
    times = sample_times(config.game.tau, config.game.samples)[:, None, None]
    tables = np.zeros((len(pa), 2, 2, 2))
    slow = config.crowd.crowd_yield_factor
    for x in (0, 1):
        for y in (0, 1):
            vel_a, vel_b = va * (1.0 if x else slow), vb * (1.0 if y else slow)
            a_t = pa[None] + times * vel_a[None]
            b_t = pb[None] + times * vel_b[None]
            gap = circle_distance(a_t, r, b_t, r)
            head_a, head_b = headings(vel_a, ha), headings(vel_b, hb)
            b_pays = charged_cost(gap, head_a[None], vel_a[None], b_t - a_t, vel_b[None], zones)
            a_pays = charged_cost(gap, head_b[None], vel_b[None], a_t - b_t, vel_a[None], zones)
            tables[:, 0, x, y] = a_pays.max(axis=0)
            tables[:, 1, x, y] = b_pays.max(axis=0)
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

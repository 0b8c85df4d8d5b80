"""Pedestrians: shoppers who walk to shops, dwell, move on and leave (DESIGN §2.2).

State lives in numpy arrays (one row per pedestrian) so steering is vectorised.  The
crowd keeps its size: a shopper who leaves through a gate is replaced by a new one
(a fresh id) entering at a gate, reusing the same physics body.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.config import CrowdConfig
from sim.strategies import STRATEGIES

Array = NDArray[np.float64]

WALKING, DWELLING, LEAVING = 0, 1, 2
ARRIVAL_DISTANCE = 0.45  # m from a shop entrance or gate that counts as arrived


@dataclass
class Crowd:
    """Per-pedestrian arrays; index k is the k-th pedestrian body."""

    ids: NDArray[np.int64]
    pref_speed: Array
    state: NDArray[np.int64]
    target: NDArray[np.int64]  # index into the world's stacked distance fields
    dwell_until: Array
    visits_left: NDArray[np.int64]
    yield_until: Array  # s; a pedestrian who played C gives way until then
    yield_factor: Array  # (N,) share of its speed kept while giving way
    defy_until: Array  # s; a pedestrian who played D against the robot keeps its course until then
    aside: Array  # (N, 2) sideways velocity while giving way (zero: only slow down)
    heading: Array
    intent: Array  # (N, 2) velocity it would have if it walked on (its D move)
    strategy: NDArray[np.int64]  # index into STRATEGIES
    status: Array
    assertiveness: Array
    perceived_robot_status: Array
    next_id: int

    @property
    def size(self) -> int:
        return len(self.ids)


def draw_strategies(rng: np.random.Generator, config: CrowdConfig, n: int) -> NDArray[np.int64]:
    names = [name for name, _ in config.strategy_mix]
    unknown = sorted(set(names) - set(STRATEGIES))
    if unknown:
        raise ValueError(f"unknown strategy in strategy_mix: {', '.join(unknown)}")
    weights = np.array([w for _, w in config.strategy_mix], dtype=float)
    picks = rng.choice(len(names), size=n, p=weights / weights.sum())
    return np.array([STRATEGIES.index(names[p]) for p in picks], dtype=np.int64)


def new_crowd(rng: np.random.Generator, config: CrowdConfig, n_shops: int) -> Crowd:
    """A crowd of ``config.size`` shoppers, each heading for a random shop."""
    n = config.size
    speed = np.clip(
        rng.normal(config.speed_mean, config.speed_sd, n), config.speed_min, config.speed_max
    )
    return Crowd(
        ids=np.arange(n, dtype=np.int64),
        pref_speed=speed,
        state=np.full(n, WALKING, dtype=np.int64),
        target=rng.integers(0, n_shops, n).astype(np.int64),
        dwell_until=np.zeros(n),
        visits_left=rng.integers(1, config.shops_per_visit_max + 1, n).astype(np.int64),
        yield_until=np.zeros(n),
        yield_factor=np.ones(n),
        defy_until=np.zeros(n),
        aside=np.zeros((n, 2)),
        heading=rng.uniform(-np.pi, np.pi, n),
        intent=np.zeros((n, 2)),
        strategy=draw_strategies(rng, config, n),
        status=rng.uniform(0.0, 1.0, n),
        assertiveness=rng.uniform(0.0, 0.3, n),
        perceived_robot_status=np.clip(config.robot_status + rng.normal(0.0, 0.1, n), 0, 1),
        next_id=n,
    )


def respawn(
    crowd: Crowd, k: int, rng: np.random.Generator, config: CrowdConfig, n_shops: int
) -> None:
    """Replace pedestrian k by a newcomer (new id, speed, shops, strategy)."""
    crowd.ids[k] = crowd.next_id
    crowd.next_id += 1
    crowd.pref_speed[k] = np.clip(
        rng.normal(config.speed_mean, config.speed_sd), config.speed_min, config.speed_max
    )
    crowd.state[k] = WALKING
    crowd.target[k] = rng.integers(0, n_shops)
    crowd.visits_left[k] = rng.integers(1, config.shops_per_visit_max + 1)
    crowd.yield_until[k] = 0.0
    crowd.yield_factor[k] = 1.0
    crowd.defy_until[k] = 0.0
    crowd.aside[k] = 0.0
    crowd.strategy[k] = draw_strategies(rng, config, 1)[0]
    crowd.status[k] = rng.uniform(0.0, 1.0)
    crowd.assertiveness[k] = rng.uniform(0.0, 0.3)
    crowd.perceived_robot_status[k] = np.clip(config.robot_status + rng.normal(0.0, 0.1), 0, 1)

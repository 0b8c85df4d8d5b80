"""The paper's data protocol (§3, §6) with scripted bot operators in place of people.

The operators are a family (:data:`FAMILIES`): ``perceptual`` (the default, deciding from
what the page shows, :mod:`sim.perceptual_operators`) or ``paper-like`` (deciding from
five of the 13 features, :mod:`sim.paper_operators`).  Perceptual rows also keep the
scene's cues (``scene_*`` columns) and the reaction time, so a decision can be replayed.

A *phase* (``train`` or ``test``) asks each scenario for a quota of decisions.  Crossings
of a scenario are played round-robin by the participants (each crossing by a fresh noise
stream of its participant, so crossings are independent and can run in parallel), until
every participant has played ``min_crossings`` of them and the pool holds the quota; the
quota is then drawn uniformly from the pool.  The training phase asks for 90 % of its
decisions from scenarios a and b and the rest from d (none from c, the unseen scenario);
the test phase asks for the same number in each of a, b, c and d.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

import numpy as np
import pandas as pd

from sim.config import scenario_config
from sim.operators import Operator
from sim.paper_operators import paper_like_operator
from sim.perceptual_operators import PerceptualOperator, perceptual_operator
from sim.perceptual_scene import Scene
from sim.runner import decision_row, show_scene
from sim.world import EpisodeEnd, World

__all__ = [
    "FAMILIES",
    "SCENE_COLUMNS",
    "Crossing",
    "Phase",
    "record_phase",
    "record_phase_pools",
    "train_quotas",
]

FAMILIES = ("perceptual", "paper-like")
SCENE_COLUMNS = tuple(f"scene_{name}" for name in Scene.__dataclass_fields__)

PHASES = ("train", "test")
STUDY = "reproduce"
_EXPECTED_DECISIONS = 30  # a conservative guess per crossing, to schedule the first batch

CrossingDone = Callable[[int, int], None]  # (crossings done, crossings scheduled so far)


def train_quotas(total: int) -> dict[str, int]:
    """The paper's training mix: 90 % from a and b (split evenly), 10 % from d, none from c."""
    if total < 3:
        raise ValueError(f"a training set needs at least 3 decisions, got {total}")
    d = max(1, round(0.1 * total))
    a = (total - d + 1) // 2
    return {"a": a, "b": total - d - a, "d": d}


@dataclass(frozen=True)
class Phase:
    """What one phase records: decisions per scenario, from which participants."""

    name: str  # "train" or "test"
    quotas: Mapping[str, int]  # scenario -> decisions
    participants: int
    seed: int
    min_crossings: int = 1  # per participant and scenario
    operators: str = "perceptual"  # the family, one of FAMILIES

    def __post_init__(self) -> None:
        if self.name not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {self.name!r}")
        if self.operators not in FAMILIES:
            raise ValueError(f"operators must be one of {FAMILIES}, got {self.operators!r}")
        if self.participants < 1 or self.min_crossings < 0:
            raise ValueError("need participants >= 1 and min_crossings >= 0")


@dataclass(frozen=True)
class Crossing:
    """One headless crossing of a scenario by one participant."""

    phase: str
    scenario: str
    index: int  # k-th crossing of this scenario in this phase
    participant: int
    world_seed: int
    family_seed: int  # seed of the operator family
    operators: str = "perceptual"  # the family, one of FAMILIES

    @property
    def run(self) -> str:
        return f"{self.phase}-{self.scenario}-{self.index:03d}"


def _code(text: str) -> int:
    return int.from_bytes(text.encode(), "big")


def crossing(phase: Phase, scenario: str, index: int) -> Crossing:
    """The ``index``-th crossing of ``scenario``: its participant and world seed."""
    # Scenarios start at different participants so short quotas spread over everyone.
    offset = "abcdefghijklmnopqrstuvwxyz".find(scenario[:1]) * 5
    participant = (index + max(offset, 0)) % phase.participants
    entropy = [phase.seed, _code(phase.name), _code(scenario), index]
    world_seed = int(np.random.SeedSequence(entropy).generate_state(1)[0] & 0x7FFFFFFF)
    return Crossing(
        phase.name, scenario, index, participant, world_seed, phase.seed, phase.operators
    )


def crossing_operator(job: Crossing) -> Operator:
    """The crossing's participant, of the crossing's family."""
    if job.operators == "perceptual":
        return perceptual_operator(job.participant, job.family_seed)
    return paper_like_operator(job.participant, job.family_seed, stream=job.world_seed)


def _episode(job: Crossing, operator: Operator) -> list[dict[str, Any]]:
    """The crossing's decision rows; a perceptual operator's with its cues and RT."""
    world = World(scenario_config(job.scenario)).reset(seed=job.world_seed)
    rows: list[dict[str, Any]] = []
    while not isinstance(event := world.advance(), EpisodeEnd):
        assert event is not None
        show_scene(operator, world)
        move = operator.decide(event)
        row = decision_row(event, move, "bot")
        if isinstance(operator, PerceptualOperator) and operator.last_scene is not None:
            cues = operator.last_scene.to_json()
            row.update({f"scene_{k}": v for k, v in cues.items()})
            row["reaction_time_ms"] = operator.last_reaction_time_ms
        rows.append(row)
        world.decide(move)
    return rows


def play_crossing(job: Crossing) -> list[dict[str, Any]]:
    """Play one crossing with its participant; the decision rows with their context."""
    operator = crossing_operator(job)
    rows = _episode(job, operator)
    for row in rows:
        row.update(
            study=STUDY,
            participant=f"p{job.participant + 1:02d}",
            run=job.run,
            operator=operator.name,
            phase=job.phase,
        )
    return rows


class _Runner:
    """Plays batches of crossings, inline or in a process pool, in a fixed order."""

    def __init__(self, jobs: int, done: CrossingDone | None) -> None:
        # forkserver: a fresh worker even when the caller runs threads (a progress bar).
        context = get_context("forkserver")
        self.pool = ProcessPoolExecutor(jobs, mp_context=context) if jobs > 1 else None
        self.done = done
        self.played = 0
        self.scheduled = 0

    def play(self, batch: Sequence[Crossing]) -> list[list[dict[str, Any]]]:
        self.scheduled += len(batch)
        results = []
        mapped = self.pool.map(play_crossing, batch) if self.pool else map(play_crossing, batch)
        for rows in mapped:
            results.append(rows)
            self.played += 1
            if self.done is not None:
                self.done(self.played, self.scheduled)
        return results

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def _scenario_pool(
    phase: Phase, scenario: str, quota: int, runner: _Runner
) -> list[dict[str, Any]]:
    pool: list[dict[str, Any]] = []
    index = 0
    need = max(phase.min_crossings * phase.participants, math.ceil(quota / _EXPECTED_DECISIONS))
    while True:
        batch = [crossing(phase, scenario, k) for k in range(index, index + need)]
        index += need
        for rows in runner.play(batch):
            pool.extend(rows)
        if len(pool) >= quota:
            return pool
        # Schedule what the decisions seen so far suggest is still missing (at least one).
        per_crossing = max(len(pool) / index, 1.0)
        need = max(1, math.ceil((quota - len(pool)) / per_crossing))


def record_phase(phase: Phase, *, jobs: int = 1, done: CrossingDone | None = None) -> pd.DataFrame:
    """Record the phase's decisions: one row per game, quota rows per scenario.

    Rows keep the 13 features, the label and the context columns (participant, run,
    scenario, seed, …) plus ``operator`` and ``phase``; the order is scenario, then run,
    then decision.  The same phase gives the same table whatever ``jobs`` is.
    """
    return record_phase_pools(phase, jobs=jobs, done=done)[0]


def record_phase_pools(
    phase: Phase, *, jobs: int = 1, done: CrossingDone | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """:func:`record_phase` and the whole pool it drew from (every decision played)."""
    runner = _Runner(jobs, done)
    kept, pools = [], []
    try:
        for scenario, quota in phase.quotas.items():
            if quota <= 0:
                continue
            pool = _scenario_pool(phase, scenario, quota, runner)
            rng = np.random.default_rng([phase.seed, _code(phase.name), _code(scenario), 99])
            keep = np.sort(rng.choice(len(pool), size=quota, replace=False))
            kept.append(pd.DataFrame([pool[i] for i in keep]))
            pools.append(pd.DataFrame(pool))
    finally:
        runner.close()
    if not kept:
        raise ValueError("the phase asks for no decisions")
    return pd.concat(kept, ignore_index=True), pd.concat(pools, ignore_index=True)

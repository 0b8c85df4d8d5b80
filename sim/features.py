"""The 13 features of a decision (the paper's Table 1) and the request a decision maker answers."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

Move = Literal["C", "D"]
MOVES: tuple[Move, Move] = ("C", "D")

PAYOFF_NAMES: tuple[str, ...] = ("RCC", "RCD", "RDC", "RDD", "OCC", "OCD", "ODC", "ODD")
EXTERNAL_NAMES: tuple[str, ...] = ("Nd", "delta_mission", "delta_social", "delta_smax", "td")
FEATURE_NAMES: tuple[str, ...] = PAYOFF_NAMES + EXTERNAL_NAMES

# Context kept beside every decision row (DESIGN §2.6); the sim fills what it knows.
CONTEXT_COLUMNS: tuple[str, ...] = (
    "study",
    "participant",
    "run",
    "scenario",
    "seed",
    "conflict_index",
    "game_index",
    "sim_time",
    "n_opponents",
    "decided_by",
    "reaction_time_ms",
)


@dataclass(frozen=True)
class DecisionRequest:
    """A game of a micro-conflict waiting for the robot's move.

    ``features`` holds the 13 features by name.  ``R``/``O`` payoffs are costs (lower is
    better): ``RCD`` is the robot's cost when the robot plays C and the principal opponent D.
    """

    scenario: str
    seed: int
    decision_index: int  # 0-based count of decisions asked so far in this run
    conflict_index: int  # 0-based index of the micro-conflict in this run
    game_index: int  # 0-based index of the game within its micro-conflict
    sim_time: float  # s since reset
    features: dict[str, float]
    opponents: tuple[int, ...]  # pedestrian ids, principal first
    urgent: bool
    # Robot's cost per (robot move, joint opponent moves) over all 2^(n-1) combinations,
    # keys like "C|DC" (robot C; first opponent D, second C).
    robot_costs_by_combination: dict[str, float] = field(default_factory=dict)

    @property
    def principal_opponent(self) -> int:
        return self.opponents[0]

    @property
    def n_opponents(self) -> int:
        return len(self.opponents)

    def feature_vector(self) -> np.ndarray:
        """The 13 features in ``FEATURE_NAMES`` order, as float64."""
        return np.array([self.features[name] for name in FEATURE_NAMES], dtype=np.float64)

    def to_json(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "decision_index": self.decision_index,
            "conflict_index": self.conflict_index,
            "game_index": self.game_index,
            "sim_time": self.sim_time,
            "features": {name: float(self.features[name]) for name in FEATURE_NAMES},
            "opponents": list(self.opponents),
            "n_opponents": self.n_opponents,
            "urgent": self.urgent,
            "robot_costs_by_combination": dict(self.robot_costs_by_combination),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> DecisionRequest:
        return cls(
            scenario=str(data["scenario"]),
            seed=int(data["seed"]),
            decision_index=int(data["decision_index"]),
            conflict_index=int(data["conflict_index"]),
            game_index=int(data["game_index"]),
            sim_time=float(data["sim_time"]),
            features={name: float(data["features"][name]) for name in FEATURE_NAMES},
            opponents=tuple(int(i) for i in data["opponents"]),
            urgent=bool(data["urgent"]),
            robot_costs_by_combination=dict(data.get("robot_costs_by_combination", {})),
        )

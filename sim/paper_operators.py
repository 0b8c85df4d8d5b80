"""Paper-like bot operators: scripted stand-ins for the paper's twelve human participants.

Each operator decides from the five features the paper found informative (§4.1.2: td,
delta_mission, ODC, RCC, delta_social) and ignores the other eight.  Its choice is a
noisy logistic rule on log-scaled features::

    phi(x) = log(1 + x / scale)                    # costs and delays span decades
    z      = bias + sum_k weight_k * phi(x_k)      # > 0 leans towards D
    P(D)   = lapse / 2 + (1 - lapse) * sigmoid(z)

and the move is drawn from P(D) with the operator's own generator.  The signs: the later
the robot already is (td, delta_mission) and the dearer waiting is for it (RCC, its cost
of (C, C): under the paper's reading that operators assumed dove opponents, RCC is what
giving way costs), the more it keeps going (D); the more the pedestrian would pay for
stepping aside (ODC, its cost when the robot plays D and it plays C: a pedestrian who
would pay much is unlikely to yield, and forcing it is rude) and the worse the conflict
looks (delta_social), the more it gives way (C).  phi does not saturate, so lateness
keeps pushing towards D; on an urgent mission delta_mission and RCC grow exponentially
with the delay and soon outweigh any conflict.  Weights, bias
(assertiveness) and lapse rate differ per participant, drawn from ``(seed, participant)``.

This is a stand-in for data, not a model of people (see docs/reproduce.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.features import DecisionRequest, Move

INFORMATIVE: tuple[str, ...] = ("td", "delta_mission", "ODC", "RCC", "delta_social")
UNINFORMATIVE: tuple[str, ...] = ("Nd", "RCD", "RDD", "OCD", "delta_smax")


@dataclass(frozen=True)
class PaperLikeModel:
    """The population the participants are drawn from (defaults tuned to ~75 % learnable)."""

    # Scale per feature, in the feature's unit: phi(scale) = log 2.
    scales: tuple[tuple[str, float], ...] = (
        ("td", 5.0),  # s
        ("delta_mission", 5.0),  # mission cost (1 per s when non-urgent)
        ("ODC", 6.0),  # opponent's cost of (robot D, opponent C)
        ("RCC", 4.0),  # robot's cost of (C, C)
        ("delta_social", 5.0),  # social cost predicted for this micro-conflict
    )
    # Mean weight per feature on phi; the sign is the direction (+ towards D).
    weights: tuple[tuple[str, float], ...] = (
        ("td", 3.0),
        ("delta_mission", 2.0),
        ("ODC", -3.0),
        ("RCC", 3.0),
        ("delta_social", -3.0),
    )
    weight_spread: float = 0.35  # log-normal sigma of each participant's weight magnitudes
    bias_mean: float = -2.4
    bias_sd: float = 0.5  # participants differ in assertiveness
    lapse_range: tuple[float, float] = (0.05, 0.15)  # chance of a random move, per participant

    def __post_init__(self) -> None:
        names = ([n for n, _ in self.scales], [n for n, _ in self.weights])
        if any(found != list(INFORMATIVE) for found in names):
            raise ValueError(f"scales and weights must name {INFORMATIVE} in that order")
        if any(s <= 0.0 for _, s in self.scales):
            raise ValueError("scales must be positive")
        lo, hi = self.lapse_range
        if not 0.0 <= lo <= hi <= 1.0:
            raise ValueError(f"lapse_range must satisfy 0 <= lo <= hi <= 1, got {self.lapse_range}")


DEFAULT_MODEL = PaperLikeModel()


@dataclass(frozen=True)
class PaperLikeProfile:
    """One participant's decision rule: weights on the squashed features, bias and lapse."""

    participant: int
    weights: tuple[tuple[str, float], ...]  # (feature, weight towards D), INFORMATIVE order
    scales: tuple[tuple[str, float], ...]
    bias: float
    lapse: float

    def score(self, features: dict[str, float]) -> float:
        """The logit z of playing D for a feature dict (only INFORMATIVE keys are read)."""
        z = self.bias
        for (name, weight), (_, scale) in zip(self.weights, self.scales, strict=True):
            x = max(float(features[name]), 0.0)  # costs and delays are never negative
            z += weight * math.log1p(x / scale)
        return z

    def p_defect(self, features: dict[str, float]) -> float:
        """P(D) for a feature dict: the logistic of :meth:`score`, mixed with the lapse."""
        z = self.score(features)
        logistic = 1.0 / (1.0 + math.exp(-z)) if z >= 0 else math.exp(z) / (1.0 + math.exp(z))
        return self.lapse / 2.0 + (1.0 - self.lapse) * logistic


def paper_like_profile(
    participant: int, seed: int = 0, model: PaperLikeModel = DEFAULT_MODEL
) -> PaperLikeProfile:
    """Participant ``participant``'s rule, drawn from ``model`` with ``(seed, participant)``."""
    rng = np.random.default_rng([seed, participant, 0])
    n = len(INFORMATIVE)
    magnitudes = np.exp(rng.normal(0.0, model.weight_spread, n))
    weights = tuple(
        (name, float(w * m)) for (name, w), m in zip(model.weights, magnitudes, strict=True)
    )
    bias = float(rng.normal(model.bias_mean, model.bias_sd))
    lapse = float(rng.uniform(*model.lapse_range))
    return PaperLikeProfile(participant, weights, model.scales, bias, lapse)


@dataclass
class PaperLikeOperator:
    """A paper-like participant as an :class:`~sim.operators.Operator`.

    ``stream`` separates the noise of independent sessions of the same participant (one
    per crossing, so crossings can run in any order or in parallel and stay reproducible).
    """

    profile: PaperLikeProfile
    seed: int = 0
    stream: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        if not self.name:
            self.name = f"paper-like-{self.profile.participant}"

    def decide(self, request: DecisionRequest) -> Move:
        """D with the profile's probability, drawn per (run seed, decision)."""
        key = [self.seed, self.profile.participant, 1, self.stream, request.seed]
        draw = np.random.default_rng([*key, request.decision_index]).random()
        return "D" if draw < self.profile.p_defect(request.features) else "C"


def paper_like_operator(
    participant: int, seed: int = 0, stream: int = 0, model: PaperLikeModel = DEFAULT_MODEL
) -> PaperLikeOperator:
    """Participant ``participant`` (0-based) of the family seeded by ``seed``."""
    return PaperLikeOperator(paper_like_profile(participant, seed, model), seed, stream)


def paper_like_operators(
    n: int = 12, seed: int = 0, model: PaperLikeModel = DEFAULT_MODEL
) -> list[PaperLikeOperator]:
    """The ``n`` participants of the family seeded by ``seed`` (stream 0)."""
    if n < 1:
        raise ValueError(f"need at least one participant, got {n}")
    return [paper_like_operator(p, seed, 0, model) for p in range(n)]

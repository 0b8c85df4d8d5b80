"""Decision makers for the robot's games: one ``decide(request)`` protocol for all of them.

The human (over the WebSocket), scripted bots (here) and trained models (``learners``)
all implement :class:`Operator`.  Bots that draw random numbers own a seeded generator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from sim.features import DecisionRequest, Move


@runtime_checkable
class Operator(Protocol):
    """Anything that chooses the robot's move in a game."""

    name: str

    def decide(self, request: DecisionRequest) -> Move: ...


@dataclass
class Dove:
    """Always gives way (C)."""

    name: str = "dove"

    def decide(self, request: DecisionRequest) -> Move:
        return "C"


@dataclass
class Hawk:
    """Never gives way (D)."""

    name: str = "hawk"

    def decide(self, request: DecisionRequest) -> Move:
        return "D"


@dataclass
class BestResponse:
    """Best response assuming a dove opponent: the cheaper of RCC and RDC (ties: D)."""

    name: str = "best-response"

    def decide(self, request: DecisionRequest) -> Move:
        f = request.features
        return "C" if f["RCC"] < f["RDC"] else "D"


@dataclass
class Threshold:
    """Keeps going once it is late or when the opponent would pay little for yielding.

    Plays D when the accumulated delay ``td`` reaches ``max_delay_s`` or the opponent's
    cost of giving way ``ODC`` is at most ``max_odc``; otherwise C.
    """

    max_delay_s: float = 6.0
    max_odc: float = 4.0
    name: str = "threshold"

    def decide(self, request: DecisionRequest) -> Move:
        f = request.features
        return "D" if f["td"] >= self.max_delay_s or f["ODC"] <= self.max_odc else "C"


@dataclass
class Noisy:
    """Wraps an operator and flips its move with probability ``p`` (bounded rationality).

    Each flip is drawn from a generator of its own keyed by ``(seed, run seed, decision
    index)``, so a bot's moves in a run depend only on that run's seed and the bot's own
    parameters: run S of a batch is reproduced by ``--seed S --runs 1``, and a repeated
    prompt gets the same move.
    """

    inner: Operator
    p: float = 0.1
    seed: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        if not 0.0 <= self.p <= 1.0:
            raise ValueError(f"flip probability must be in [0, 1], got {self.p}")
        if not self.name:
            self.name = f"noisy-{self.inner.name}"

    def decide(self, request: DecisionRequest) -> Move:
        move = self.inner.decide(request)
        draw = np.random.default_rng([self.seed, request.seed, request.decision_index]).random()
        if draw < self.p:
            return "D" if move == "C" else "C"
        return move


BOT_OPERATORS: dict[str, Callable[[int], Operator]] = {
    "dove": lambda seed: Dove(),
    "hawk": lambda seed: Hawk(),
    "best-response": lambda seed: BestResponse(),
    "threshold": lambda seed: Threshold(),
    "noisy-best-response": lambda seed: Noisy(BestResponse(), p=0.15, seed=seed),
    "noisy-threshold": lambda seed: Noisy(Threshold(), p=0.15, seed=seed),
}


def bot_operator(name: str, seed: int = 0) -> Operator:
    """A scripted operator by name (see ``BOT_OPERATORS``).

    ``noisy:NAME:P`` wraps any bot; ``paper-like:K`` is participant K (0-based) of the
    paper-like family seeded by ``seed`` (``sim.paper_operators``), ``perceptual:K`` of the
    perceptual family (``sim.perceptual_operators``; it watches the scene: call its
    ``see(snapshot)`` before each ``decide``).
    """
    if name.startswith("perceptual:"):
        from sim.perceptual_operators import perceptual_operator

        try:
            participant = int(name.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"perceptual:K needs a participant number, got {name!r}") from None
        if participant < 0:
            raise ValueError(f"perceptual:K needs a participant number >= 0, got {name!r}")
        return perceptual_operator(participant, seed)
    if name.startswith("paper-like:"):
        from sim.paper_operators import paper_like_operator

        try:
            participant = int(name.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"paper-like:K needs a participant number, got {name!r}") from None
        return paper_like_operator(participant, seed)
    if name.startswith("noisy:"):
        _, inner, p = (name.split(":") + ["0.1"])[:3]
        return Noisy(bot_operator(inner, seed), p=float(p), seed=seed)
    try:
        return BOT_OPERATORS[name](seed)
    except KeyError:
        known = ", ".join(sorted(BOT_OPERATORS))
        raise ValueError(
            f"unknown operator {name!r}; known: {known}, noisy:NAME:P, paper-like:K, perceptual:K"
        ) from None

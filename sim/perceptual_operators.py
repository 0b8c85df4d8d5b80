"""Perceptual bot operators: scripted participants who decide from what the page shows.

A participant sees the canvas, not the 13 features.  Each operator reads the cues of
:class:`~sim.perceptual_scene.Scene` from the snapshot at the prompt (``see``) and
chooses with a noisy logistic rule::

    z = assertiveness
        + impatience · log(1 + delay / 4 s) · (1 + urgency · banner)  # late → D
        + urgency · banner · clock                                    # urgent clock → D
        − near · exp(−gap / 1.5 m) − closing · max(speed, 0)          # close, closing → C
        − cone · [its cone covers the path] − crowd · log(1 + people) # in the way → C
    P(D) = lapse / 2 + (1 − lapse) · σ(z)

Traits (assertiveness, impatience, sensitivity to urgency, caution weights, lapse rate
and a log-normal reaction-time distribution) are drawn per participant from
``(seed, participant)``.  Each move's noise comes from a generator seeded by
``(seed, participant, the run's world seed, stream, decision index)``, so a bot's moves
depend only on the run and its own traits (a prompt shown again gets the same move);
``stream`` gives the same person another independent draw (the replay that measures
its consistency).  A stand-in for data, not a model of people
(docs/reproduce.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.features import DecisionRequest, Move
from sim.perceptual_scene import Scene, read_scene

__all__ = [
    "DEFAULT_MODEL",
    "PerceptualModel",
    "PerceptualOperator",
    "PerceptualProfile",
    "perceptual_operator",
    "perceptual_profile",
]

CAUTIONS: tuple[str, ...] = ("near", "closing", "cone", "crowd")
_DELAY_SCALE_S = 4.0  # s; impatience is log(1 + delay / this)
_NEAR_SCALE_M = 1.5  # m; the pull of a close opponent decays over this gap
_STALE_S = 1e-3  # s; a scene older than the prompt by more than this is not the prompt's


@dataclass(frozen=True)
class PerceptualModel:
    """The population the participants are drawn from (defaults tuned in docs/reproduce.md)."""

    assertiveness: tuple[float, float] = (-3.0, 1.0)  # normal mean, sd
    impatience: tuple[float, float] = (4.0, 0.4)  # log-normal median, sigma
    urgency: tuple[float, float] = (0.8, 0.5)  # log-normal median, sigma
    cautions: tuple[tuple[str, float], ...] = (
        ("near", 7.0),  # weight at a zero gap
        ("closing", 3.0),  # per m/s of closing speed
        ("cone", 3.0),  # when the opponent's cone covers the robot's path
        ("crowd", 1.5),  # per log(1 + people near)
    )
    caution_spread: float = 0.35  # log-normal sigma of each caution weight
    lapse_range: tuple[float, float] = (0.03, 0.12)  # chance of a random move
    reaction_median_s: tuple[float, float] = (1.2, 0.25)  # log-normal median, sigma
    reaction_sigma: tuple[float, float] = (0.25, 0.5)  # uniform range of the RT's log-sd
    hesitation: tuple[float, float] = (0.3, 1.0)  # uniform; hard calls take this much longer

    def __post_init__(self) -> None:
        if tuple(name for name, _ in self.cautions) != CAUTIONS:
            raise ValueError(f"cautions must name {CAUTIONS} in that order")
        lo, hi = self.lapse_range
        if not 0.0 <= lo <= hi <= 1.0:
            raise ValueError(f"lapse_range must satisfy 0 <= lo <= hi <= 1, got {self.lapse_range}")


DEFAULT_MODEL = PerceptualModel()


def _logistic(z: float) -> float:
    return 1.0 / (1.0 + math.exp(-z)) if z >= 0 else math.exp(z) / (1.0 + math.exp(z))


@dataclass(frozen=True)
class PerceptualProfile:
    """One participant's traits."""

    participant: int
    assertiveness: float  # bias towards D
    impatience: float  # weight of the delay shown
    urgency: float  # how much the urgent banner adds
    cautions: tuple[tuple[str, float], ...]  # CAUTIONS order, each pushing towards C
    lapse: float
    reaction_median_s: float
    reaction_sigma: float
    hesitation: float

    def score(self, scene: Scene) -> float:
        """The logit z of playing D in ``scene``."""
        c = dict(self.cautions)
        banner = 1.0 if scene.urgent else 0.0
        lateness = math.log1p(max(scene.delay_s, 0.0) / _DELAY_SCALE_S)
        return (
            self.assertiveness
            + self.impatience * lateness * (1.0 + self.urgency * banner)
            + self.urgency * banner * scene.clock_fraction
            - c["near"] * math.exp(-scene.distance_m / _NEAR_SCALE_M)
            - c["closing"] * max(scene.closing_speed, 0.0)
            - c["cone"] * (1.0 if scene.cone_on_path else 0.0)
            - c["crowd"] * math.log1p(scene.people_near)
        )

    def p_defect(self, scene: Scene) -> float:
        """P(D) in ``scene``: the logistic of :meth:`score`, mixed with the lapse."""
        return self.lapse / 2.0 + (1.0 - self.lapse) * _logistic(self.score(scene))

    def reaction_time_ms(self, scene: Scene, rng: np.random.Generator) -> float:
        """A reaction time: log-normal, slower the closer the call is to even."""
        doubt = math.exp(-abs(self.score(scene)))  # 1 at an even call, → 0 at an easy one
        median = self.reaction_median_s * (1.0 + self.hesitation * doubt)
        return float(1000.0 * median * math.exp(self.reaction_sigma * rng.standard_normal()))

    def traits(self) -> dict[str, Any]:
        return {
            "assertiveness": self.assertiveness,
            "impatience": self.impatience,
            "urgency": self.urgency,
            **{f"caution_{name}": weight for name, weight in self.cautions},
            "lapse": self.lapse,
            "reaction_median_s": self.reaction_median_s,
            "reaction_sigma": self.reaction_sigma,
            "hesitation": self.hesitation,
        }


def perceptual_profile(
    participant: int, seed: int = 0, model: PerceptualModel = DEFAULT_MODEL
) -> PerceptualProfile:
    """Participant ``participant``'s traits, drawn from ``model`` with ``(seed, participant)``."""
    if participant < 0:
        raise ValueError(f"participant must be >= 0, got {participant}")
    rng = np.random.default_rng([seed, participant, 0])

    def log_normal(median_sigma: tuple[float, float]) -> float:
        median, sigma = median_sigma
        return float(median * math.exp(sigma * rng.standard_normal()))

    assertiveness = float(rng.normal(*model.assertiveness))
    impatience = log_normal(model.impatience)
    urgency = log_normal(model.urgency)
    cautions = tuple(
        (name, log_normal((weight, model.caution_spread))) for name, weight in model.cautions
    )
    return PerceptualProfile(
        participant=participant,
        assertiveness=assertiveness,
        impatience=impatience,
        urgency=urgency,
        cautions=cautions,
        lapse=float(rng.uniform(*model.lapse_range)),
        reaction_median_s=log_normal(model.reaction_median_s),
        reaction_sigma=float(rng.uniform(*model.reaction_sigma)),
        hesitation=float(rng.uniform(*model.hesitation)),
    )


@dataclass
class PerceptualOperator:
    """A perceptual participant as an :class:`~sim.operators.Operator` that also watches.

    Call :meth:`see` with every snapshot the page would draw (at least the one at the
    prompt), then :meth:`decide`; ``last_reaction_time_ms`` is the time it took.
    """

    profile: PerceptualProfile
    seed: int = 0
    stream: int = 0
    name: str = ""
    last_scene: Scene | None = field(default=None, init=False)
    last_reaction_time_ms: float | None = field(default=None, init=False)
    _snapshot: Mapping[str, Any] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.name:
            self.name = f"perceptual-{self.profile.participant}"

    def _generator(self, request: DecisionRequest, purpose: int) -> np.random.Generator:
        """A draw of its own per run, game and purpose: a repeated prompt gets the same move."""
        key = [self.seed, self.profile.participant, request.seed, self.stream]
        return np.random.default_rng([*key, request.decision_index, purpose])

    def see(self, snapshot: Mapping[str, Any]) -> None:
        """The frame the page draws now (the last one before a prompt is the prompt's)."""
        self._snapshot = snapshot

    def scene_for(self, request: DecisionRequest) -> Scene:
        """The cues of ``request``'s prompt from the last snapshot seen."""
        shown = self._snapshot
        if shown is None:
            raise ValueError(f"{self.name} decides from the page: call see(snapshot) first")
        if abs(float(shown.get("t", request.sim_time)) - request.sim_time) > _STALE_S:
            raise ValueError(
                f"{self.name} last saw t={shown.get('t')} s, but the prompt is at "
                f"t={request.sim_time} s: show it the prompt's snapshot"
            )
        return read_scene(shown, request.opponents)

    def decide(self, request: DecisionRequest) -> Move:
        scene = self.scene_for(request)
        self.last_scene = scene
        reactions = self._generator(request, 2)  # RTs never shift the moves
        self.last_reaction_time_ms = self.profile.reaction_time_ms(scene, reactions)
        return self.move_in(scene, self._generator(request, 1))

    def move_in(self, scene: Scene, rng: np.random.Generator) -> Move:
        """The move drawn from P(D) in ``scene`` with ``rng``."""
        return "D" if rng.random() < self.profile.p_defect(scene) else "C"


def perceptual_operator(
    participant: int, seed: int = 0, stream: int = 0, model: PerceptualModel = DEFAULT_MODEL
) -> PerceptualOperator:
    """Participant ``participant`` (0-based) of the family seeded by ``seed``."""
    return PerceptualOperator(perceptual_profile(participant, seed, model), seed, stream)

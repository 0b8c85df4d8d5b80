"""Hand-built decision requests for tests of operators and models."""

from __future__ import annotations

from sim.features import FEATURE_NAMES, DecisionRequest


def decision_request(default: float = 0.0, **features: float) -> DecisionRequest:
    """A request of scenario a whose 13 features are ``default`` except those given."""
    values = dict.fromkeys(FEATURE_NAMES, default) | features
    return DecisionRequest(scenario="a", seed=0, decision_index=0, conflict_index=0,
                           game_index=0, sim_time=1.0, features=values, opponents=(3,),
                           urgent=True)  # fmt: skip

"""Mission costs: linear when not urgent, escalating when urgent (DESIGN §2.4)."""

from __future__ import annotations

import math

import pytest

from sim.config import MissionConfig
from sim.mission import marginal_mission_cost, mission_cost

URGENT, RELAXED = MissionConfig(urgent=True), MissionConfig(urgent=False)


def test_non_urgent_is_linear():
    assert mission_cost(5.0, RELAXED) == pytest.approx(5.0)
    assert mission_cost(10.0, RELAXED) == pytest.approx(10.0)
    assert marginal_mission_cost(0.0, 1.0, RELAXED) == pytest.approx(1.0)
    assert marginal_mission_cost(30.0, 1.0, RELAXED) == pytest.approx(1.0)


def test_urgent_escalates():
    assert mission_cost(20.0, URGENT) == pytest.approx(20.0 * (math.e - 1.0))
    marginals = [marginal_mission_cost(t, 1.0, URGENT) for t in (0.0, 10.0, 20.0, 40.0)]
    assert marginals == sorted(marginals)
    assert marginals[0] == pytest.approx(20.0 * (math.exp(0.05) - 1.0))  # 1.0254
    assert marginals[-1] > 2.0 * marginals[0]
    assert mission_cost(-1.0, URGENT) == 0.0

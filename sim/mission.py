"""Mission cost of the time a robot or pedestrian has lost (DESIGN §2.4)."""

from __future__ import annotations

import math

from sim.config import MissionConfig


def mission_cost(delay: float, mission: MissionConfig) -> float:
    """M(t): ``w·t`` for a non-urgent mission, ``w·T·(exp(t/T) − 1)`` for an urgent one."""
    t = max(delay, 0.0)
    if mission.urgent:
        return mission.weight * mission.urgency_time * math.expm1(t / mission.urgency_time)
    return mission.weight * t


def marginal_mission_cost(delay: float, extra: float, mission: MissionConfig) -> float:
    """What ``extra`` seconds of delay cost on top of ``delay`` already lost."""
    return mission_cost(delay + extra, mission) - mission_cost(delay, mission)

"""How pedestrians choose C or D in their games (DESIGN §2.5).

Every function is pure; the world draws the uniform numbers from its own generator.
Payoff arrays are costs indexed ``[robot_move, own_move]`` with 0 = C and 1 = D.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

STRATEGIES: tuple[str, ...] = ("quantal", "fictitious", "nash", "dove", "hawk", "status")

Array = NDArray[np.float64]


def expected_costs(own: Array, p_robot_c: float) -> tuple[float, float]:
    """Expected cost of playing C and D when the robot gives way with probability p."""
    c = p_robot_c * own[0, 0] + (1 - p_robot_c) * own[1, 0]
    d = p_robot_c * own[0, 1] + (1 - p_robot_c) * own[1, 1]
    return float(c), float(d)


def quantal_p_cooperate(own: Array, p_robot_c: float, rationality: float) -> float:
    """Logit quantal response: P(C) = 1 / (1 + exp(−λ (E_D − E_C)))."""
    e_c, e_d = expected_costs(own, p_robot_c)
    z = float(np.clip(rationality * (e_d - e_c), -50.0, 50.0))
    return 1.0 / (1.0 + math.exp(-z))


def nash_p_cooperate(robot: Array, own: Array, p_robot_c: float) -> float:
    """P(C) of the pedestrian's mixed-equilibrium strategy of the 2×2 cost game.

    The pedestrian mixes so that the robot is indifferent; without an interior mixed
    equilibrium it plays its best response to its belief.
    """
    # Robot's cost of C: q·R[0,0] + (1−q)·R[0,1]; of D: q·R[1,0] + (1−q)·R[1,1].
    denom = (robot[0, 0] - robot[0, 1]) - (robot[1, 0] - robot[1, 1])
    if abs(denom) > 1e-9:
        q = (robot[1, 1] - robot[0, 1]) / denom
        if 0.0 < q < 1.0:
            return float(q)
    e_c, e_d = expected_costs(own, p_robot_c)
    return 1.0 if e_c < e_d else 0.0


def fictitious_belief(robot_c: int, robot_d: int, prior: float, weight: float = 2.0) -> float:
    """Smoothed frequency of the robot's C moves in this conflict, starting from the prior."""
    return (weight * prior + robot_c) / (weight + robot_c + robot_d)


def status_move(status: float, assertiveness: float, opponent_status: float) -> str:
    """Status-consistent play: D against anyone of lower perceived status, always the same."""
    return "D" if status + assertiveness > opponent_status else "C"


def choose_move(
    strategy: str,
    *,
    robot: Array,
    own: Array,
    belief: float,
    rationality: float,
    status: float,
    assertiveness: float,
    opponent_status: float,
    u: float,
) -> str:
    """The pedestrian's move, given a uniform draw ``u`` in [0, 1) from the world's generator."""
    if strategy == "dove":
        return "C"
    if strategy == "hawk":
        return "D"
    if strategy == "status":
        return status_move(status, assertiveness, opponent_status)
    if strategy == "quantal":
        return "C" if u < quantal_p_cooperate(own, belief, rationality) else "D"
    if strategy == "fictitious":
        e_c, e_d = expected_costs(own, belief)
        return "C" if e_c < e_d else "D"
    if strategy == "nash":
        return "C" if u < nash_p_cooperate(robot, own, belief) else "D"
    raise ValueError(f"unknown strategy {strategy!r}; known: {', '.join(STRATEGIES)}")

"""Micro-conflicts of the robot: their life cycle, games and the 13 features (DESIGN §2.5–2.6)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.config import MissionConfig
from sim.lookahead import GameCosts
from sim.mission import marginal_mission_cost


@dataclass
class MicroConflict:
    """A series of games between the robot and one or more pedestrians."""

    index: int
    opponents: list[int]  # pedestrian ids, principal first
    started_at: float  # s
    nd: int  # pedestrians within d of the robot at the start
    delta_mission: float  # M(t_delay) at the start
    td: float  # t_delay at the start, s
    delta_smax: float  # largest social cost of any earlier conflict
    delta_social: float | None = None  # social part of RDD at the first game
    games: int = 0
    robot_c: dict[int, int] = field(default_factory=dict)  # per opponent: robot C seen
    robot_d: dict[int, int] = field(default_factory=dict)
    mutual_yields: dict[int, int] = field(default_factory=dict)  # per opponent: (C, C) in a row
    max_social: float = 0.0  # largest social cost the robot incurred in it


@dataclass(frozen=True)
class Game:
    """One game: payoffs for the principal opponent, everyone's costs and drawn moves."""

    robot: np.ndarray  # (2, 2) robot's costs [robot move, principal move]
    principal: np.ndarray  # (2, 2) principal opponent's costs [robot move, own move]
    opponents_own: list[np.ndarray]  # each opponent's (2, 2) costs [robot move, own move]
    robot_by_combination: dict[str, float]
    opponent_moves: tuple[str, ...]  # drawn at the start, revealed after the robot's move
    robot_social_dd: float
    costs: GameCosts  # every roll-out's costs, to compare with what is then played


def robot_mission_costs(costs: GameCosts, td: float, mission: MissionConfig) -> np.ndarray:
    """Marginal mission cost of each roll-out's delay, given the delay already lost."""
    return np.array([marginal_mission_cost(td, d, mission) for d in costs.robot_delay])


def game_tables(
    costs: GameCosts, td: float, mission: MissionConfig, pedestrian_weight: float
) -> tuple[np.ndarray, list[np.ndarray], dict[str, float]]:
    """2×2 tables for every opponent (others walking on) and the robot's cost per combination."""
    robot_total = costs.robot_social + robot_mission_costs(costs, td, mission)
    by_combo = {c: float(v) for c, v in zip(costs.combos, robot_total, strict=True)}
    k = costs.opponent_social.shape[1]
    index = {c: n for n, c in enumerate(costs.combos)}
    robot_tables, own_tables = [], []
    for i in range(k):
        r = np.zeros((2, 2))
        o = np.zeros((2, 2))
        for x, rm in enumerate("CD"):
            for y, om in enumerate("CD"):
                moves = "".join(om if j == i else "D" for j in range(k))
                n = index[f"{rm}|{moves}"]
                r[x, y] = robot_total[n]
                o[x, y] = (
                    costs.opponent_social[n, i] + pedestrian_weight * costs.opponent_delay[n, i]
                )
        robot_tables.append(r)
        own_tables.append(o)
    return robot_tables[0], own_tables, by_combo


def features(conflict: MicroConflict, robot: np.ndarray, principal: np.ndarray) -> dict[str, float]:
    """The 13 features of a game (paper Table 1), named as in ``sim.features``."""
    assert conflict.delta_social is not None
    return {
        "RCC": float(robot[0, 0]),
        "RCD": float(robot[0, 1]),
        "RDC": float(robot[1, 0]),
        "RDD": float(robot[1, 1]),
        "OCC": float(principal[0, 0]),
        "OCD": float(principal[0, 1]),
        "ODC": float(principal[1, 0]),
        "ODD": float(principal[1, 1]),
        "Nd": float(conflict.nd),
        "delta_mission": float(conflict.delta_mission),
        "delta_social": float(conflict.delta_social),
        "delta_smax": float(conflict.delta_smax),
        "td": float(conflict.td),
    }

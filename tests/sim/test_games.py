"""Payoffs by look-ahead and the conflict rule on hand-built encounters (DESIGN §2.3, §2.5a)."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import MissionConfig, RobotConfig, ZoneConfig
from sim.conflicts import game_tables
from sim.lookahead import joint_moves, pair_dd_social, price_rollouts, roll_out
from sim.strategies import nash_p_cooperate, quantal_p_cooperate
from sim.zones import charged_cost, entering_share
from tests.sim.scenes import head_on, scene

ZONES = ZoneConfig()
URGENT = MissionConfig(urgent=True)


def tables(sc, opponents=(0,), td=0.0):
    costs = price_rollouts(sc, list(opponents), ZONES, tau=1.0, samples=10, substeps=3)
    robot, own, by_combo = game_tables(costs, td, URGENT, 1.0)
    return costs, robot, own, by_combo


def test_entering_is_charged_by_the_intruders_own_closing_speed():
    to_a = np.array([[1.0, 0.0]])  # from b to a
    assert entering_share(np.array([[0.0, 0.0]]), to_a, ZONES)[0] == 0.0  # standing
    assert entering_share(np.array([[-1.0, 0.0]]), to_a, ZONES)[0] == 0.0  # moving away
    assert entering_share(np.array([[0.25, 0.0]]), to_a, ZONES)[0] == pytest.approx(0.5)
    assert entering_share(np.array([[1.3, 0.0]]), to_a, ZONES)[0] == 1.0
    half = ZoneConfig(standing_share=0.5)
    assert entering_share(np.array([[0.0, 0.0]]), to_a, half)[0] == pytest.approx(0.5)
    # b stands 0.3 m from a walking a: the intrusion exists, but b did not enter.
    gap = np.array([0.3])
    cost = charged_cost(
        gap, 0.0, np.array([[1.0, 0.0]]), np.array([[0.8, 0.0]]), np.zeros((1, 2)), ZONES
    )
    assert cost[0] == 0.0


def test_a_standing_robot_pays_nothing_for_a_pedestrian_who_walks_into_it():
    costs, robot, _, _ = tables(head_on(1.5))
    c_rows = [costs.combos.index("C|C"), costs.combos.index("C|D")]
    assert (costs.robot_social[c_rows] == 0.0).all()
    # Its C row is flat (RCC = RCD): only the mission cost of the second it stands.
    assert robot[0, 0] == robot[0, 1] == pytest.approx(20 * np.expm1(1 / 20), abs=1e-9)
    # The pedestrian who walks on into the standing robot pays for it.
    _, _, own, _ = tables(head_on(1.5))
    assert own[0][0, 1] > 1.0


def test_head_on_encounter_is_a_hawk_dove_game_and_dd_stops_the_robot():
    costs, robot, own, _ = tables(head_on(3.5))
    r, o = robot, own[0]
    # Robot: against a yielding pedestrian D is best, against a walker C is (RDC < RCC, RCD < RDD).
    assert r[1, 0] < r[0, 0] and r[0, 1] < r[1, 1]
    # Pedestrian: the same anti-coordination (OCD < OCC, ODC < ODD).
    assert o[0, 1] < o[0, 0] and o[1, 0] < o[1, 1]
    # (D, D) is the worst outcome for the robot.
    assert r[1, 1] == r.max()
    # Closer in, (D, D) brings the robot's safety layer to a stop: it loses time.
    near = price_rollouts(head_on(2.0), [0], ZONES, tau=1.0, samples=10, substeps=3)
    dd, dc = near.combos.index("D|D"), near.combos.index("D|C")
    assert near.robot_delay[dd] > 0.4
    assert near.robot_delay[dd] > near.robot_delay[dc] + 0.1  # a yielding walker costs less


def test_conflict_starts_when_dd_has_social_cost():
    assert pair_dd_social(head_on(3.5), ZONES, 1.0, 10)[0] > 0
    assert pair_dd_social(head_on(12.0), ZONES, 1.0, 10)[0] == 0
    # Walking away from the robot, ahead of it and faster: nothing to resolve.
    away = scene([(12.0, 10.0)], [1.3], direction=(1.0, 0.0))
    assert pair_dd_social(away, ZONES, 1.0, 10)[0] == 0


def test_pedestrians_walk_around_a_standing_robot():
    sc = head_on(4.0, lateral=0.1)
    moves = joint_moves(sc, [], [""], 6.0)
    out = roll_out(sc, moves, [], ZONES, tau=6.0, samples=60, substeps=2)
    # Row 0: the robot stands (C) for 6 s.  The walker goes round it and never touches.
    assert out.ped_into_robot[0, 0] < ZONES.contact_cost
    # It goes round at a distance, not merely off the body (keeping clear alone would let
    # it slide along the robot's side, deep in its personal space: charged ~9).
    assert out.ped_into_robot[0, 0] < 1.0
    assert out.robot_social[0] == 0.0


def test_the_safety_layer_stops_the_robot_before_a_standing_shopper():
    sc = scene([(12.0, 10.0)], [1.3], walking=[False])  # a shopper 2 m ahead, dwelling
    moves = joint_moves(sc, [], [""], 4.0)
    out = roll_out(sc, moves, [], ZONES, tau=4.0, samples=40, substeps=3)
    # Row 1: the robot drives on (D); it stops short of the body instead of pushing it,
    # at the default stop gap (0.25 m; a fixed figure, not the scene's own setting).
    travelled = 4.0 - out.robot_delay[1]
    gap = 2.0 - travelled - sc.robot.length / 2 - sc.crowd.radius
    assert gap >= RobotConfig().safety_stop_gap - 0.05
    assert out.robot_social[1] < ZONES.contact_cost  # it never touches the shopper
    assert travelled > 0.5


def test_three_player_game_prices_every_combination():
    sc = scene([(13.5, 10.0), (12.0, 11.0)], [1.3, 1.0])
    costs = price_rollouts(sc, [0, 1], ZONES, tau=1.0, samples=10, substeps=1)
    assert len(costs.combos) == 2 * 2**2
    assert set(costs.combos) == {f"{r}|{a}{b}" for r in "CD" for a in "CD" for b in "CD"}
    _, own, by_combo = game_tables(costs, 0.0, MissionConfig(), 1.0)
    assert len(own) == 2 and len(by_combo) == 8


def test_strategies():
    own = np.array([[1.0, 0.0], [1.0, 8.0]])  # [robot move, own move]: DD is very costly
    assert quantal_p_cooperate(own, 0.0, rationality=2.0) > 0.99  # facing a hawk: yield
    assert quantal_p_cooperate(own, 1.0, rationality=2.0) < 0.5  # facing a dove: walk on
    robot = np.array([[1.0, 3.0], [0.0, 8.0]])
    q = nash_p_cooperate(robot, own, 0.5)
    # The robot is indifferent: q·1 + (1−q)·3 = q·0 + (1−q)·8  ->  q = 5/6
    assert q == pytest.approx(5 / 6)

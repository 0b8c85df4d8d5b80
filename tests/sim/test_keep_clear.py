"""Pedestrians do not walk into the robot (sim.keep_clear): nobody touches a standing dove robot."""

from __future__ import annotations

import numpy as np
import pytest

import sim.dynamics
from sim import DecisionRequest, EpisodeEnd, World, bot_operator
from sim.config import scenario_config
from sim.keep_clear import KEEP_CLEAR_GAP, box_gap_and_normal, keep_clear_of_robot

HALF_L, HALF_W, RADIUS, DT = 0.455, 0.25, 0.25, 1 / 30


def walk_towards_box(velocity: tuple[float, float], start: tuple[float, float]) -> np.ndarray:
    """Positions of one pedestrian commanded at ``velocity`` for 5 s beside a standing robot."""
    pos = np.array([start], dtype=float)
    vel = np.array([velocity], dtype=float)
    track = []
    for _ in range(150):
        kept = keep_clear_of_robot(
            vel, pos, np.zeros(2), np.zeros(2), 0.0, HALF_L, HALF_W, RADIUS, DT
        )
        pos = pos + kept * DT
        track.append(pos[0].copy())
    return np.array(track)


def test_a_pedestrian_walking_straight_at_the_robot_stops_short():
    track = walk_towards_box((1.3, 0.0), (-2.0, 0.0))
    gap, _ = box_gap_and_normal(np.zeros(2), 0.0, HALF_L, HALF_W, track, RADIUS)
    assert gap.min() >= KEEP_CLEAR_GAP - 1e-9
    assert gap[-1] == pytest.approx(KEEP_CLEAR_GAP, abs=1e-6)  # it got there and waits


def test_an_oblique_pedestrian_slides_past_instead_of_stopping():
    track = walk_towards_box((1.0, 0.4), (-1.5, -0.6))
    gap, _ = box_gap_and_normal(np.zeros(2), 0.0, HALF_L, HALF_W, track, RADIUS)
    assert gap.min() >= KEEP_CLEAR_GAP - 1e-9
    assert track[-1, 0] > HALF_L + RADIUS  # it went round the robot's side and on


def test_the_normal_points_out_of_the_box_everywhere():
    rng = np.random.default_rng(3)
    pos = rng.uniform(-1.5, 1.5, (500, 2))
    heading = 0.7
    gap, normal = box_gap_and_normal(np.array([0.2, -0.1]), heading, HALF_L, HALF_W, pos, RADIUS)
    assert np.allclose(np.hypot(normal[:, 0], normal[:, 1]), 1.0)
    # Stepping along the normal never brings a body closer to the box.
    gap_after, _ = box_gap_and_normal(
        np.array([0.2, -0.1]), heading, HALF_L, HALF_W, pos + 0.01 * normal, RADIUS
    )
    assert np.all(gap_after >= gap - 1e-12)


def dove_contacts(seeds: tuple[int, ...]) -> int:
    """Robot contacts of dove crossings of the dense crowd (seed 9 had 13 before the rule)."""
    total = 0
    for seed in seeds:
        world = World(scenario_config("b", time_limit_s=110.0)).reset(seed=seed)
        bot = bot_operator("dove", seed)
        while not isinstance(event := world.advance(), EpisodeEnd):
            assert isinstance(event, DecisionRequest)
            world.decide(bot.decide(event))
        total += world.episode.physics.robot_contacts
    return total


def test_nobody_walks_into_a_dove_robot_in_the_dense_crowd():
    assert dove_contacts((0, 9)) == 0


def test_without_the_rule_pedestrians_walk_into_the_dove_robot(monkeypatch):
    monkeypatch.setattr(sim.dynamics, "keep_clear_of_robot", lambda vel, *args: vel)
    assert dove_contacts((9,)) > 0

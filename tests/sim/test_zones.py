"""Zone costs on hand-worked geometry (DESIGN §2.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.config import ZoneConfig
from sim.zones import (
    box_circle_distance,
    circle_distance,
    intrusion_cost,
    movement_cone_cost,
    personal_space_cost,
    rear_stretch,
)

Z = ZoneConfig()  # r_p = 0.4572 m, r_s = 1.2192 m, c_personal = 10, c_cone = 5


@pytest.mark.parametrize(
    ("d", "expected"),
    [
        (0.0, 10.0),  # full cost at contact distance
        (-0.2, 10.0),  # overlap is clamped to d = 0
        (Z.personal_distance / 2, 7.5),  # linear 10 -> 5 over [0, r_p]
        (Z.personal_distance, 5.0),
        ((Z.personal_distance + Z.social_distance) / 2, 2.5),  # linear 5 -> 0 over [r_p, r_s]
        (Z.social_distance, 0.0),
        (2.0, 0.0),
    ],
)
def test_personal_space_falls_linearly_to_zero_at_social_distance(d: float, expected: float):
    assert personal_space_cost(np.array(d), Z) == pytest.approx(expected)


def test_personal_space_reaches_further_ahead_than_behind():
    heading = 0.0
    ahead, behind = np.array([1.5, 0.0]), np.array([-1.5, 0.0])
    gap = 1.5 - 0.25 - 0.25  # 1.0 m edge to edge
    assert rear_stretch(heading, ahead, Z.rear_factor) == pytest.approx(1.0)
    assert rear_stretch(heading, behind, Z.rear_factor) == pytest.approx(1.5)
    assert rear_stretch(heading, np.array([0.0, 1.5]), Z.rear_factor) == pytest.approx(1.0)
    still = np.zeros(2)
    cost_ahead = intrusion_cost(np.array(gap), heading, still, ahead, Z)
    cost_behind = intrusion_cost(np.array(gap), heading, still, behind, Z)
    # ahead: 5 · (1.2192 − 1.0) / (1.2192 − 0.4572) = 1.4383; behind: 1.5 m > r_s -> 0
    assert cost_ahead == pytest.approx(5 * (Z.social_distance - 1.0) / 0.762, rel=1e-4)
    assert cost_behind == 0.0


def test_movement_cone_inside_outside():
    vel = np.array([1.0, 0.0])  # radius 3 m, half-angle 30°
    assert movement_cone_cost(vel, np.array([1.5, 0.0]), Z) == pytest.approx(2.5)
    assert movement_cone_cost(vel, np.array([1.5, 0.8]), Z) > 0  # 28° off the axis
    assert movement_cone_cost(vel, np.array([1.5, 1.5]), Z) == 0.0  # 45° off the axis
    assert movement_cone_cost(vel, np.array([3.5, 0.0]), Z) == 0.0  # beyond 3 s of travel
    assert movement_cone_cost(vel, np.array([-1.0, 0.0]), Z) == 0.0  # behind
    assert movement_cone_cost(np.array([0.05, 0.0]), np.array([0.1, 0.0]), Z) == 0.0  # too slow
    fast = np.array([2.0, 0.0])  # radius 6 m
    assert movement_cone_cost(fast, np.array([3.0, 0.0]), Z) == pytest.approx(2.5)


def test_contact_adds_to_personal_space():
    cost = intrusion_cost(np.array(-0.01), 0.0, np.zeros(2), np.array([0.49, 0.0]), Z)
    assert cost == pytest.approx(100.0 + 10.0)


def test_body_distances():
    assert circle_distance(np.zeros(2), 0.25, np.array([1.0, 0.0]), 0.25) == pytest.approx(0.5)
    # Box 0.91 × 0.5 at the origin turned 90°: its long side points along y.
    d = box_circle_distance(np.zeros(2), math.pi / 2, 0.455, 0.25, np.array([0.0, 1.0]), 0.25)
    assert d == pytest.approx(1.0 - 0.455 - 0.25)
    d = box_circle_distance(np.zeros(2), math.pi / 2, 0.455, 0.25, np.array([1.0, 0.0]), 0.25)
    assert d == pytest.approx(1.0 - 0.25 - 0.25)
    inside = box_circle_distance(np.zeros(2), 0.0, 0.455, 0.25, np.zeros(2), 0.25)
    assert inside < 0

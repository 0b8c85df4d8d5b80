"""Hand-built look-ahead scenes on an open floor (no stalls) for tests of the game model."""

from __future__ import annotations

import numpy as np

from sim.config import CrowdConfig, RobotConfig
from sim.lookahead import Scene

FLOOR = (40.0, 20.0)  # m
RESOLUTION = 0.25  # m per cell


def uniform_flow(direction: tuple[float, float]) -> np.ndarray:
    """One route target whose flow points the same way everywhere."""
    nx, ny = int(FLOOR[0] / RESOLUTION), int(FLOOR[1] / RESOLUTION)
    flow = np.zeros((1, nx, ny, 2), dtype=np.float32)
    flow[0, :, :] = np.asarray(direction, dtype=np.float32)
    return flow


def scene(
    peds: list[tuple[float, float]],
    speeds: list[float],
    *,
    robot: tuple[float, float] = (10.0, 10.0),
    direction: tuple[float, float] = (-1.0, 0.0),
    walking: list[bool] | None = None,
    crowd: CrowdConfig | None = None,
) -> Scene:
    """The robot at ``robot`` heading +x on a straight path; pedestrians walk ``direction``."""
    n = len(peds)
    walk = np.array(walking if walking is not None else [True] * n)
    pref = np.array(speeds, dtype=float)
    vel = np.array([np.asarray(direction) * s for s in speeds]).reshape(n, 2) * walk[:, None]
    start = np.asarray(robot, dtype=float)
    return Scene(
        robot_pos=start,
        robot_heading=0.0,
        robot_path=np.array([start, start + (20.0, 0.0)]),
        ped_pos=np.array(peds, dtype=float).reshape(n, 2),
        ped_vel=vel,
        ped_heading=np.full(n, float(np.arctan2(direction[1], direction[0]))),
        ped_target=np.zeros(n, dtype=np.int64),
        ped_pref_speed=pref,
        ped_walking=walk,
        ped_factor=np.ones(n),
        ped_aside=np.zeros((n, 2)),
        ped_yield_left=np.zeros(n),
        ped_defy_left=np.zeros(n),
        flow=uniform_flow(direction),
        resolution=RESOLUTION,
        crowd=crowd or CrowdConfig(),
        robot=RobotConfig(),
    )


def head_on(distance: float, speed: float = 1.3, lateral: float = 0.0) -> Scene:
    """A pedestrian ``distance`` m ahead of the robot, walking straight at it."""
    return scene([(10.0 + distance, 10.0 + lateral)], [speed])

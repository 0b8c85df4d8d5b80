"""How every agent chooses its velocity: one set of functions for the world and its look-ahead.

The world's physics step and the look-ahead's roll-outs both run this code, so a move is
priced exactly as it is then played (DESIGN §2.5a).  Each rule is a compiled kernel
(``sim.jit``) for one agent or one row of agents; the world calls it through the array
functions below, the look-ahead's compiled roll-out (``sim.rollout``) calls the kernels
directly.  Arrays may carry leading batch axes (one per roll-out): positions are
``(..., N, 2)``, the robot's ``(..., 2)``.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from sim.config import CrowdConfig, RobotConfig
from sim.jit import fitted, jit

Array = NDArray[np.float64]
PUSH_DECAY = 0.35  # m, e-folding gap of the avoidance forces
DWELLER_STOP_SPEED = 0.2  # m/s; a dwelling shopper slower than this stands still


class CrowdParams(NamedTuple):
    """The crowd's steering numbers as the compiled kernels take them (all float)."""

    avoidance_range: float
    avoidance_strength: float
    anticipation_time: float
    defiant_anticipation: float
    robot_avoidance_range: float
    robot_avoidance_decay: float
    robot_avoidance_strength: float
    relaxation_time: float
    speed_max: float


class RobotParams(NamedTuple):
    """The robot's numbers as the compiled kernels take them (all float)."""

    length: float
    width: float
    cruise_speed: float
    safety_margin: float
    safety_slow_gap: float
    safety_stop_gap: float


# Kernels are handed these numbers as a float64 array (numba types an array argument far
# faster than a named tuple) and name them again inside (``crowd_of``, ``robot_of``).


@lru_cache(maxsize=64)
def crowd_params(config: CrowdConfig) -> Array:
    return np.array([float(getattr(config, name)) for name in CrowdParams._fields])


@lru_cache(maxsize=64)
def robot_params(config: RobotConfig) -> Array:
    return np.array([float(getattr(config, name)) for name in RobotParams._fields])


@jit
def crowd_of(p):  # type: ignore[no-untyped-def]
    return CrowdParams(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8])


@jit
def robot_of(p):  # type: ignore[no-untyped-def]
    return RobotParams(p[0], p[1], p[2], p[3], p[4], p[5])


# --- kernels: one agent, or one row of agents ------------------------------------------


@jit
def closest_approach_at(rx, ry, vx, vy, horizon, reach):  # type: ignore[no-untyped-def]
    """``closest_approach`` for one pair: (direction x, y, gap, t_star)."""
    speed2 = vx**2 + vy**2
    t_star = -(rx * vx + ry * vy) / max(speed2, 1e-9)
    t_star = min(max(t_star, 0.0), horizon)
    fx, fy = rx + vx * t_star, ry + vy * t_star
    dist = math.hypot(fx, fy)
    gap = dist - reach
    dodge = (gap < 0.0 and t_star > 0.0) or dist < 1e-3
    if not dodge:
        norm = max(dist, 1e-9)
        return fx / norm, fy / norm, gap, t_star
    side = -1.0 if rx * vy - ry * vx >= 0 else 1.0
    speed = max(math.sqrt(speed2), 1e-9)
    sx, sy = -vy * side / speed, vx * side / speed
    # Close by, walking around turns into stepping back from the other's body.
    dist_now = math.hypot(rx, ry)
    closeness = math.exp(-max(dist_now - reach, 0.0) / PUSH_DECAY)
    ax = sx + rx / max(dist_now, 1e-9) * closeness
    ay = sy + ry / max(dist_now, 1e-9) * closeness
    norm = max(math.hypot(ax, ay), 1e-9)
    return ax / norm, ay / norm, gap, t_star


@jit
def pair_push_at(rx, ry, vx, vy, vix, viy, radius, c):  # type: ignore[no-untyped-def]
    """``pair_push`` for one pair (``c`` a ``CrowdParams``): the push on i, x and y."""
    dx, dy, gap, t_star = closest_approach_at(rx, ry, vx, vy, c.anticipation_time, 2 * radius)
    if not gap < c.avoidance_range:
        return 0.0, 0.0
    ahead = 1.0 if -(rx * vix + ry * viy) > 0 else 0.0
    weight = (
        math.exp(-max(gap, 0.0) / PUSH_DECAY)
        * math.exp(-t_star / c.anticipation_time)
        * (0.6 + 0.4 * ahead)
    )
    return c.avoidance_strength * weight * dx, c.avoidance_strength * weight * dy


@jit
def pedestrian_push_row(pos, intended, vel, radius, reach2, c, out):  # type: ignore[no-untyped-def]
    """``pedestrian_push`` of one crowd (N, 2) into ``out``; pairs farther than √reach2 skipped."""
    n = pos.shape[0]
    for i in range(n):
        px = py = 0.0
        for j in range(n):
            if j == i:
                continue
            rx, ry = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]
            if not rx**2 + ry**2 < reach2:
                continue
            fx, fy = pair_push_at(
                rx,
                ry,
                intended[i, 0] - vel[j, 0],
                intended[i, 1] - vel[j, 1],
                vel[i, 0],
                vel[i, 1],
                radius,
                c,
            )
            px += fx
            py += fy
        out[i, 0], out[i, 1] = px, py


@jit
def robot_push_row(pos, intended, robot, robot_vel, robot_radius, radius, horizon, c, out):  # type: ignore[no-untyped-def]
    """``robot_push`` of one crowd (N, 2) into ``out``."""
    for i in range(pos.shape[0]):
        dx, dy, gap, t_star = closest_approach_at(
            pos[i, 0] - robot[0],
            pos[i, 1] - robot[1],
            intended[i, 0] - robot_vel[0],
            intended[i, 1] - robot_vel[1],
            horizon[i],
            robot_radius + radius,
        )
        if gap < c.robot_avoidance_range:
            weight = math.exp(-max(gap, 0.0) / c.robot_avoidance_decay) * math.exp(
                -t_star / max(horizon[i], 1e-9)
            )
            out[i, 0] = c.robot_avoidance_strength * weight * dx
            out[i, 1] = c.robot_avoidance_strength * weight * dy
        else:
            out[i, 0] = out[i, 1] = 0.0


@jit
def desired_row(flow, resolution, target, pos, pref_speed, walking, out):  # type: ignore[no-untyped-def]
    """``desired_velocities`` of one crowd (N, 2) into ``out``."""
    nx, ny = flow.shape[1], flow.shape[2]
    for k in range(pos.shape[0]):
        i = min(max(int(pos[k, 0] / resolution), 0), nx - 1)
        j = min(max(int(pos[k, 1] / resolution), 0), ny - 1)
        speed = pref_speed[k] * (1.0 if walking[k] else 0.0)
        out[k, 0] = np.float64(flow[target[k], i, j, 0]) * speed
        out[k, 1] = np.float64(flow[target[k], i, j, 1]) * speed


@jit
def crowd_target_at(dx, dy, factor, ax, ay, px, py, relaxation_time):  # type: ignore[no-untyped-def]
    """``crowd_targets`` for one pedestrian: x and y."""
    return dx * factor + ax + px * relaxation_time, dy * factor + ay + py * relaxation_time


@jit
def relaxed_at(vx, vy, tx, ty, walking, dt, c):  # type: ignore[no-untyped-def]
    """``relaxed_velocities`` for one pedestrian: x and y."""
    rate = min(1.0, dt / c.relaxation_time)
    nx, ny = vx + (tx - vx) * rate, vy + (ty - vy) * rate
    speed = math.hypot(nx, ny)
    if not walking and speed < DWELLER_STOP_SPEED:
        return 0.0, 0.0
    cap = min(1.0, c.speed_max / max(speed, 1e-9))
    return nx * cap, ny * cap


@jit
def safety_at(robot, direction, ped_pos, radius, r):  # type: ignore[no-untyped-def]
    """``safety_factor`` for one robot (``r`` a ``RobotParams``) among (N, 2) bodies."""
    nearest = np.inf
    ux, uy = direction[0], direction[1]
    for k in range(ped_pos.shape[0]):
        dx, dy = ped_pos[k, 0] - robot[0], ped_pos[k, 1] - robot[1]
        along = dx * ux + dy * uy
        across = dy * ux - dx * uy
        if abs(across) < r.width / 2 + radius + r.safety_margin and along > 0:
            nearest = min(nearest, along - r.length / 2 - radius)
    span = r.safety_slow_gap - r.safety_stop_gap
    return min(max((nearest - r.safety_stop_gap) / span, 0.0), 1.0)


# Row loops behind the array functions (a leading axis of rows, one per roll-out).


@jit
def _pedestrian_push_rows(pos, intended, vel, radius, reach2, params):  # type: ignore[no-untyped-def]
    c = crowd_of(params)
    out = np.empty_like(pos)
    for r in range(pos.shape[0]):
        pedestrian_push_row(pos[r], intended[r], vel[r], radius, reach2, c, out[r])
    return out


@jit
def _robot_push_rows(pos, intended, robot, robot_vel, robot_radius, radius, horizon, params):  # type: ignore[no-untyped-def]
    c = crowd_of(params)
    out = np.empty_like(pos)
    for r in range(pos.shape[0]):
        robot_push_row(
            pos[r], intended[r], robot[r], robot_vel[r], robot_radius, radius, horizon[r], c, out[r]
        )
    return out


@jit
def _desired_rows(flow, resolution, target, pos, pref_speed, walking):  # type: ignore[no-untyped-def]
    out = np.empty_like(pos)
    for r in range(pos.shape[0]):
        desired_row(flow, resolution, target, pos[r], pref_speed, walking, out[r])
    return out


@jit
def _targets(desired, factor, aside, push, relaxation_time):  # type: ignore[no-untyped-def]
    out = np.empty_like(desired)
    for k in range(desired.shape[0]):
        out[k, 0], out[k, 1] = crowd_target_at(
            desired[k, 0],
            desired[k, 1],
            factor[k],
            aside[k, 0],
            aside[k, 1],
            push[k, 0],
            push[k, 1],
            relaxation_time,
        )
    return out


@jit
def _relaxed(vel, target, walking, dt, params):  # type: ignore[no-untyped-def]
    c = crowd_of(params)
    out = np.empty_like(vel)
    for k in range(vel.shape[0]):
        out[k, 0], out[k, 1] = relaxed_at(
            vel[k, 0], vel[k, 1], target[k, 0], target[k, 1], walking[k], dt, c
        )
    return out


@jit
def _safety_rows(robot, direction, ped_pos, radius, params):  # type: ignore[no-untyped-def]
    r = robot_of(params)
    out = np.empty(robot.shape[0])
    for k in range(robot.shape[0]):
        out[k] = safety_at(robot[k], direction[k], ped_pos[k], radius, r)
    return out


@jit
def _safety_one(robot, direction, ped_pos, radius, params):  # type: ignore[no-untyped-def]
    return np.asarray(safety_at(robot, direction, ped_pos, radius, robot_of(params)))


def _rows(array: Array, tail: int) -> Array:
    """Contiguous float64 view with the leading axes folded into one."""
    split = array.ndim - tail
    if array.dtype != np.float64 or not array.flags.c_contiguous:
        array = np.ascontiguousarray(array, dtype=np.float64)
    if split == 1:
        return array
    folded: Array = array.reshape((math.prod(array.shape[:split]), *array.shape[split:]))
    return folded


# --- the array functions -------------------------------------------------------------


def desired_velocities(
    flow: NDArray[np.float32],
    resolution: float,
    target: NDArray[np.int64],
    pos: Array,
    pref_speed: Array,
    walking: NDArray[np.bool_],
) -> Array:
    """Velocity along each pedestrian's route (the distance field of its shop or gate)."""
    desired: Array = _desired_rows(
        flow,
        float(resolution),
        np.ascontiguousarray(target, dtype=np.int64),
        _rows(pos, 2),
        np.ascontiguousarray(pref_speed, dtype=np.float64),
        np.ascontiguousarray(walking, dtype=np.bool_),
    ).reshape(pos.shape)
    return desired


def closest_approach(
    rel: Array, rel_vel: Array, horizon: Array | float, reach: float
) -> tuple[Array, Array, Array]:
    """Direction to dodge in, predicted gap and time of the closest approach of two agents.

    ``rel`` points from the other agent to this one, ``rel_vel`` is this one's velocity
    relative to the other's.  The closest approach is predicted up to ``horizon`` s; when
    the two would collide there (gap < 0 with ``reach`` the sum of their radii) the
    direction is sideways, to the side this one already passes on, so it walks around
    instead of stopping in front; otherwise it points away from the other.
    """
    shape = np.broadcast_shapes(rel.shape[:-1], rel_vel.shape[:-1], np.shape(horizon))
    rel_b = np.broadcast_to(rel, (*shape, 2)).reshape(-1, 2)
    vel_b = np.broadcast_to(rel_vel, (*shape, 2)).reshape(-1, 2)
    hor_b = np.broadcast_to(np.asarray(horizon, dtype=np.float64), shape).reshape(-1)
    direction, gap, t_star = np.empty_like(rel_b), np.empty(len(hor_b)), np.empty(len(hor_b))
    for k in range(len(hor_b)):
        (rx, ry), (vx, vy) = rel_b[k], vel_b[k]
        dx, dy, gap[k], t_star[k] = closest_approach_at(rx, ry, vx, vy, hor_b[k], reach)
        direction[k] = dx, dy
    return direction.reshape((*shape, 2)), gap.reshape(shape), t_star.reshape(shape)


def interaction_reach(config: CrowdConfig, radius: float) -> float:
    """Centre distance beyond which two pedestrians cannot push each other within the horizon."""
    return 2 * radius + config.avoidance_range + 2 * config.speed_max * config.anticipation_time


def pedestrian_push(
    pos: Array, intended: Array, vel: Array, radius: float, config: CrowdConfig
) -> Array:
    """Avoidance among pedestrians, anticipating as they do the robot's, (..., N, 2).

    Pedestrian i avoids where j will be at their closest approach, predicted from i's
    route velocity and j's velocity (up to ``anticipation_time``); stronger toward those
    ahead.  Two walking head-on turn to opposite sides instead of pushing each other.
    Batched (one row per roll-out) it works on all pairs; for the world's one crowd it
    skips the pairs beyond ``interaction_reach`` (they cannot push: the same result).
    """
    if pos.shape[-2] < 2:
        return np.zeros_like(pos)
    reach = interaction_reach(config, radius)
    reach2 = np.inf if pos.ndim > 2 else reach * reach
    total: Array = _pedestrian_push_rows(
        _rows(pos, 2), _rows(intended, 2), _rows(vel, 2), radius, reach2, crowd_params(config)
    ).reshape(pos.shape)
    return total


def robot_push(
    pos: Array,
    intended: Array,
    robot_pos: Array,
    robot_vel: Array,
    robot_radius: float,
    radius: float,
    horizon: Array,
    config: CrowdConfig,
) -> Array:
    """Pedestrians see the robot and avoid where it will be (standing or moving), (..., N, 2).

    The force points away from the robot at the moment of closest approach predicted from
    where each pedestrian means to go (its route velocity) and the robot's velocity, up to
    each pedestrian's ``horizon`` (s): ``anticipation_time``
    normally, ``defiant_anticipation`` while it plays D against the robot (it keeps its
    course and only dodges at the last moment).  A head-on course is turned to one side.
    """
    push: Array = _robot_push_rows(
        _rows(pos, 2),
        _rows(intended, 2),
        _rows(robot_pos, 1),
        _rows(robot_vel, 1),
        robot_radius,
        radius,
        _rows(fitted(horizon, pos.shape[:-1], np.float64), 1),
        crowd_params(config),
    ).reshape(pos.shape)
    return push


def relaxed_velocities(
    vel: Array,
    target: Array,
    walking: NDArray[np.bool_],
    dt: float,
    config: CrowdConfig,
) -> Array:
    """Velocity relaxed toward its target, capped at the top walking speed."""
    result: Array = _relaxed(
        _rows(vel, 1),
        _rows(target, 1),
        fitted(walking, vel.shape[:-1], np.bool_).reshape(-1),
        float(dt),
        crowd_params(config),
    ).reshape(vel.shape)
    return result


def anticipation_horizons(defiant: NDArray[np.bool_], config: CrowdConfig) -> Array:
    """How far ahead (s) each pedestrian avoids the robot: less while it plays D against it."""
    horizon: Array = np.where(defiant, config.defiant_anticipation, config.anticipation_time)
    return horizon


def crowd_targets(
    desired: Array, factor: Array, aside: Array, push: Array, config: CrowdConfig
) -> Array:
    """Target velocity: the route (slowed while giving way), a step aside, avoidance."""
    shape = desired.shape
    target: Array = _targets(
        _rows(desired, 1),
        fitted(factor, shape[:-1], np.float64).reshape(-1),
        _rows(fitted(aside, shape, np.float64), 1),
        _rows(fitted(push, shape, np.float64), 1),
        float(config.relaxation_time),
    ).reshape(shape)
    return target


def step_aside(robot_pos: Array, robot_heading: float, ped_pos: Array, speed: float) -> Array:
    """Sideways velocity of a pedestrian giving way to the robot, away from its line of travel."""
    normal = np.array([-np.sin(robot_heading), np.cos(robot_heading)])
    side = (ped_pos - robot_pos) @ normal
    aside: Array = np.where(side[..., None] >= 0, normal, -normal) * speed
    return aside


def safety_factor(
    robot_pos: Array,
    direction: Array,
    ped_pos: Array,
    radius: float,
    config: RobotConfig,
) -> Array:
    """The robot's safety layer: share of cruise speed allowed by the nearest body in its way.

    A body is in the way when it lies ahead of the robot's front, within the robot's
    half-width plus its own radius plus ``safety_margin`` of its line of travel.  The
    robot slows linearly below ``safety_slow_gap`` and stops at ``safety_stop_gap``.
    """
    if robot_pos.ndim == 1 and direction.ndim == 1 and ped_pos.ndim == 2:  # the world's robot
        one: Array = _safety_one(
            _rows(robot_pos, 1)[0],
            _rows(direction, 1)[0],
            _rows(ped_pos, 2)[0],
            radius,
            robot_params(config),
        )
        return one
    factor: Array = _safety_rows(
        _rows(robot_pos, 1),
        _rows(fitted(direction, robot_pos.shape, np.float64), 1),
        _rows(fitted(ped_pos, (*robot_pos.shape[:-1], *ped_pos.shape[-2:]), np.float64), 2),
        radius,
        robot_params(config),
    ).reshape(robot_pos.shape[:-1])
    return factor

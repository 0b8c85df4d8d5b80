"""How every agent chooses its velocity: one set of pure functions for the world and its look-ahead.

The world's physics step and the look-ahead's roll-outs both call these functions, so a
move is priced exactly as it is then played (DESIGN §2.5a).  Arrays may carry leading
batch axes (one per roll-out): positions are ``(..., N, 2)``, the robot's ``(..., 2)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sim.config import CrowdConfig, RobotConfig

Array = NDArray[np.float64]
PUSH_DECAY = 0.35  # m, e-folding gap of the avoidance forces
DWELLER_STOP_SPEED = 0.2  # m/s; a dwelling shopper slower than this stands still


def desired_velocities(
    flow: NDArray[np.float32],
    resolution: float,
    target: NDArray[np.int64],
    pos: Array,
    pref_speed: Array,
    walking: NDArray[np.bool_],
) -> Array:
    """Velocity along each pedestrian's route (the distance field of its shop or gate)."""
    nx, ny = flow.shape[1], flow.shape[2]
    i = np.minimum(np.maximum((pos[..., 0] / resolution).astype(np.int64), 0), nx - 1)
    j = np.minimum(np.maximum((pos[..., 1] / resolution).astype(np.int64), 0), ny - 1)
    direction = flow[target, i, j].astype(np.float64)
    desired: Array = direction * (pref_speed * walking)[..., None]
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
    speed2 = rel_vel[..., 0] ** 2 + rel_vel[..., 1] ** 2
    t_star = -(rel[..., 0] * rel_vel[..., 0] + rel[..., 1] * rel_vel[..., 1]) / np.maximum(
        speed2, 1e-9
    )
    t_star = np.minimum(np.maximum(t_star, 0.0), horizon)
    future = rel + rel_vel * t_star[..., None]
    dist = np.hypot(future[..., 0], future[..., 1])
    gap = dist - reach
    side = np.where(rel[..., 0] * rel_vel[..., 1] - rel[..., 1] * rel_vel[..., 0] >= 0, -1.0, 1.0)
    sideways = np.stack([-rel_vel[..., 1], rel_vel[..., 0]], -1) * side[..., None]
    sideways /= np.maximum(np.sqrt(speed2), 1e-9)[..., None]
    away = future / np.maximum(dist, 1e-9)[..., None]
    # Close by, walking around turns into stepping back from the other's body.
    dist_now = np.hypot(rel[..., 0], rel[..., 1])
    back = rel / np.maximum(dist_now, 1e-9)[..., None]
    closeness = np.exp(-np.maximum(dist_now - reach, 0.0) / PUSH_DECAY)[..., None]
    around = sideways + back * closeness
    around /= np.maximum(np.hypot(around[..., 0], around[..., 1]), 1e-9)[..., None]
    dodge = ((gap < 0.0) & (t_star > 0.0)) | (dist < 1e-3)
    direction: Array = np.where(dodge[..., None], around, away)
    return direction, gap, t_star


def pair_push(
    rel: Array, rel_vel: Array, vel_i: Array, radius: float, config: CrowdConfig
) -> Array:
    """The avoidance push on i from j, for any shape of pairs (``rel`` from j to i)."""
    direction, gap, t_star = closest_approach(rel, rel_vel, config.anticipation_time, 2 * radius)
    ahead = -(rel[..., 0] * vel_i[..., 0] + rel[..., 1] * vel_i[..., 1]) > 0
    weight = np.where(
        gap < config.avoidance_range,
        np.exp(-np.maximum(gap, 0.0) / PUSH_DECAY)
        * np.exp(-t_star / config.anticipation_time)
        * (0.6 + 0.4 * ahead),
        0.0,
    )
    push: Array = config.avoidance_strength * weight[..., None] * direction
    return push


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
    works on the pairs within reach only (the same formula, ``pair_push``).
    """
    n = pos.shape[-2]
    if n < 2:
        return np.zeros_like(pos)
    if pos.ndim > 2:
        rel = pos[..., :, None, :] - pos[..., None, :, :]
        rel_vel = intended[..., :, None, :] - vel[..., None, :, :]
        vel_i = np.broadcast_to(vel[..., :, None, :], rel.shape)
        pushes = pair_push(rel, rel_vel, vel_i, radius, config)
        eye = np.eye(n, dtype=bool)
        pushes[..., eye, :] = 0.0
        total: Array = pushes.sum(axis=-2)
        return total
    d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
    reach = interaction_reach(config, radius)
    ii, jj = np.nonzero((d2 < reach * reach) & ~np.eye(n, dtype=bool))
    pushes = pair_push(pos[ii] - pos[jj], intended[ii] - vel[jj], vel[ii], radius, config)
    result = np.zeros_like(pos)
    result[:, 0] = np.bincount(ii, weights=pushes[:, 0], minlength=n)
    result[:, 1] = np.bincount(ii, weights=pushes[:, 1], minlength=n)
    return result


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
    rel = pos - robot_pos[..., None, :]
    rel_vel = intended - robot_vel[..., None, :]
    direction, gap, t_star = closest_approach(rel, rel_vel, horizon, robot_radius + radius)
    weight = np.where(
        gap < config.robot_avoidance_range,
        np.exp(-np.maximum(gap, 0.0) / config.robot_avoidance_decay)
        * np.exp(-t_star / np.maximum(horizon, 1e-9)),
        0.0,
    )
    push: Array = config.robot_avoidance_strength * weight[..., None] * direction
    return push


def relaxed_velocities(
    vel: Array,
    target: Array,
    walking: NDArray[np.bool_],
    dt: float,
    config: CrowdConfig,
) -> Array:
    """Velocity relaxed toward its target, capped at the top walking speed."""
    new_vel = vel + (target - vel) * min(1.0, dt / config.relaxation_time)
    speed = np.hypot(new_vel[..., 0], new_vel[..., 1])
    new_vel = new_vel * np.minimum(1.0, config.speed_max / np.maximum(speed, 1e-9))[..., None]
    standing = ~walking & (speed < DWELLER_STOP_SPEED)
    result: Array = np.where(standing[..., None], 0.0, new_vel)
    return result


def anticipation_horizons(defiant: NDArray[np.bool_], config: CrowdConfig) -> Array:
    """How far ahead (s) each pedestrian avoids the robot: less while it plays D against it."""
    horizon: Array = np.where(defiant, config.defiant_anticipation, config.anticipation_time)
    return horizon


def crowd_targets(
    desired: Array, factor: Array, aside: Array, push: Array, config: CrowdConfig
) -> Array:
    """Target velocity: the route (slowed while giving way), a step aside, avoidance."""
    target: Array = desired * factor[..., None] + aside + push * config.relaxation_time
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
    disp = ped_pos - robot_pos[..., None, :]
    along = disp[..., 0] * direction[..., None, 0] + disp[..., 1] * direction[..., None, 1]
    across = disp[..., 1] * direction[..., None, 0] - disp[..., 0] * direction[..., None, 1]
    in_way = (np.abs(across) < config.width / 2 + radius + config.safety_margin) & (along > 0)
    gap = np.where(in_way, along - config.length / 2 - radius, np.inf)
    nearest = gap.min(axis=-1) if gap.shape[-1] else np.full(gap.shape[:-1], np.inf)
    span = config.safety_slow_gap - config.safety_stop_gap
    factor: Array = np.minimum(np.maximum((nearest - config.safety_stop_gap) / span, 0.0), 1.0)
    return factor

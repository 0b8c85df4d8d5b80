"""The numpy formulas the compiled kernels replaced (sim as of 8e3935d, the roll-out with
keep-clear as of ad229cc): the reference.

``tests/sim/test_kernels.py`` checks ``sim.zones``, ``sim.steering``, ``sim.keep_clear``,
the crowd's pair games (``sim.crowd_games.pair_costs``) and the compiled roll-out
(``sim.rollout``) against these on random inputs.  Kept as written then: vectorised
numpy over any leading axes, one readable expression per rule.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config import CrowdConfig, RobotConfig, WorldConfig, ZoneConfig

Array = NDArray[np.float64]
MOVING_SPEED = 0.05  # m/s; slower agents keep their last heading

# --- sim/zones.py ---


def circle_distance(a_pos: Array, a_radius: float, b_pos: Array, b_radius: float) -> Array:
    """Edge-to-edge distance between circles (negative when they overlap)."""
    gap: Array = np.hypot(*np.moveaxis(b_pos - a_pos, -1, 0)) - a_radius - b_radius
    return gap


def box_circle_distance(
    box_pos: Array,
    box_heading: Array | float,
    half_length: float,
    half_width: float,
    circle_pos: Array,
    radius: float,
) -> Array:
    """Edge-to-edge distance from an oriented box to circles (negative on overlap)."""
    disp = circle_pos - box_pos
    c, s = np.cos(box_heading), np.sin(box_heading)
    u = disp[..., 0] * c + disp[..., 1] * s
    v = -disp[..., 0] * s + disp[..., 1] * c
    du = np.abs(u) - half_length
    dv = np.abs(v) - half_width
    outside = np.hypot(np.maximum(du, 0.0), np.maximum(dv, 0.0))
    inside = np.minimum(np.maximum(du, dv), 0.0)
    gap: Array = outside + inside - radius
    return gap


def rear_stretch(a_heading: Array | float, disp_ab: Array, rear_factor: float) -> Array:
    """Factor applied to distances behind ``a``: 1 ahead and abeam, ``rear_factor`` right behind.

    ``d' = d · (1 + (k − 1) · max(0, −cos θ))`` with θ the angle between a's heading and
    the direction from a to b, so the personal space reaches further in front.
    """
    norm = np.hypot(disp_ab[..., 0], disp_ab[..., 1])
    along = disp_ab[..., 0] * np.cos(a_heading) + disp_ab[..., 1] * np.sin(a_heading)
    cos_theta = np.where(norm > 1e-9, along / np.maximum(norm, 1e-9), 1.0)
    stretch: Array = 1.0 + (rear_factor - 1.0) * np.maximum(0.0, -cos_theta)
    return stretch


def contact_cost(gap: Array, zones: ZoneConfig) -> Array:
    """``c_contact`` where bodies touch or overlap."""
    cost: Array = np.where(gap <= 0.0, zones.contact_cost, 0.0)
    return cost


def personal_space_cost(distance: Array, zones: ZoneConfig) -> Array:
    """Linear fall-off: c at d=0, c/2 at the personal distance, 0 at the social distance."""
    d = np.maximum(distance, 0.0)
    r_p, r_s, c = zones.personal_distance, zones.social_distance, zones.personal_cost
    inner = c * (1.0 - 0.5 * d / r_p)
    outer = 0.5 * c * (r_s - d) / (r_s - r_p)
    cost: Array = np.where(d <= r_p, inner, np.where(d < r_s, outer, 0.0))
    return cost


def movement_cone_cost(a_vel: Array, disp_ab: Array, zones: ZoneConfig) -> Array:
    """``c_cone · (1 − dist/radius)`` when b's centre lies in a's movement cone.

    The cone is a circular sector with apex at a, axis along a's velocity, radius
    ``cone_time · |v_a|`` and half-angle ``cone_half_angle``; it exists only while a moves
    faster than ``cone_min_speed``.
    """
    speed = np.hypot(a_vel[..., 0], a_vel[..., 1])
    radius = zones.cone_time * speed
    dist = np.hypot(disp_ab[..., 0], disp_ab[..., 1])
    along = (disp_ab[..., 0] * a_vel[..., 0] + disp_ab[..., 1] * a_vel[..., 1]) / np.maximum(
        speed, 1e-9
    )
    within_angle = along >= dist * np.cos(zones.cone_half_angle)
    inside = (speed > zones.cone_min_speed) & (dist < radius) & within_angle
    cost: Array = np.where(inside, zones.cone_cost * (1.0 - dist / np.maximum(radius, 1e-9)), 0.0)
    return cost


def intrusion_cost(
    gap: Array, a_heading: Array | float, a_vel: Array, disp_ab: Array, zones: ZoneConfig
) -> Array:
    """What b pays for where it stands relative to a: contact + personal space + cone."""
    oriented = gap * rear_stretch(a_heading, disp_ab, zones.rear_factor)
    total: Array = (
        contact_cost(gap, zones)
        + personal_space_cost(oriented, zones)
        + movement_cone_cost(a_vel, disp_ab, zones)
    )
    return total


def entering_share(b_vel: Array, disp_ba: Array, zones: ZoneConfig) -> Array:
    """Share of an intrusion into a's zones that b pays: entering is an act (DESIGN §2.3).

    ``closing`` is b's own speed toward a (``disp_ba`` points from b to a).  The share
    grows linearly with it and is 1 from ``full_charge_speed`` on; an agent standing still
    or moving away pays ``standing_share`` (default 0: "a person can avoid occurring
    social costs by avoiding to enter the specified zones").
    """
    dist = np.hypot(disp_ba[..., 0], disp_ba[..., 1])
    closing = (b_vel[..., 0] * disp_ba[..., 0] + b_vel[..., 1] * disp_ba[..., 1]) / np.maximum(
        dist, 1e-9
    )
    moving = np.minimum(np.maximum(closing / zones.full_charge_speed, 0.0), 1.0)
    share: Array = zones.standing_share + (1.0 - zones.standing_share) * moving
    return share


def charged_cost(
    gap: Array,
    a_heading: Array | float,
    a_vel: Array,
    disp_ab: Array,
    b_vel: Array,
    zones: ZoneConfig,
) -> Array:
    """What b is charged for its place in a's zones: the intrusion times b's entering share."""
    cost: Array = intrusion_cost(gap, a_heading, a_vel, disp_ab, zones) * entering_share(
        b_vel, -disp_ab, zones
    )
    return cost


# --- sim/steering.py ---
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


# --- sim/lookahead.py ---


def headings(vel: Array, fallback: Array) -> Array:
    """Direction of motion, or the stored heading for agents standing still."""
    moving = np.hypot(vel[..., 0], vel[..., 1]) > MOVING_SPEED
    result: Array = np.where(moving, np.arctan2(vel[..., 1], vel[..., 0]), fallback)
    return result


def along_path(path: Array, distances: Array) -> tuple[Array, Array]:
    """Points (and unit directions) at the given arc lengths along a polyline."""
    seg = np.diff(path, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    if len(seg_len) == 0 or seg_len.sum() < 1e-9:
        n = len(distances)
        return np.repeat(path[:1], n, axis=0), np.zeros((n, 2))
    cum = np.concatenate(([0.0], np.cumsum(seg_len)))
    d = np.minimum(np.maximum(distances, 0.0), cum[-1])
    idx = np.minimum(np.maximum(np.searchsorted(cum, d, side="right") - 1, 0), len(seg_len) - 1)
    frac = (d - cum[idx]) / np.maximum(seg_len[idx], 1e-12)
    points = path[idx] + seg[idx] * frac[:, None]
    dirs = seg[idx] / np.maximum(seg_len[idx], 1e-12)[:, None]
    at_end = d >= cum[-1] - 1e-9
    dirs[at_end] = 0.0
    return points, dirs


def roll_out(
    scene: Any,
    moves: Any,
    opponents: list[int],
    zones: ZoneConfig,
    tau: float,
    samples: int,
    substeps: int,
) -> tuple[Array, ...]:
    """Integrate every joint move for tau (samples × substeps steps) and charge the costs."""
    crowd, robot = scene.crowd, scene.robot
    n_rows, n = moves.factor.shape
    dt = tau / (samples * substeps)
    robot_radius = robot.length / 2
    travelled = np.zeros(n_rows)
    r_pos = np.repeat(scene.robot_pos[None, :], n_rows, axis=0)
    r_head = np.full(n_rows, scene.robot_heading)
    r_vel = np.zeros((n_rows, 2))
    p_pos = np.repeat(scene.ped_pos[None], n_rows, axis=0)
    p_vel = np.repeat(scene.ped_vel[None], n_rows, axis=0)
    p_head = np.repeat(scene.ped_heading[None], n_rows, axis=0)
    robot_social = np.zeros(n_rows)
    per_ped = np.zeros((n_rows, n))
    into_robot = np.zeros((n_rows, n))
    opp_social = np.zeros((n_rows, len(opponents)))
    intended = desired_velocities(
        scene.flow,
        scene.resolution,
        scene.ped_target,
        scene.ped_pos,
        scene.ped_pref_speed,
        scene.ped_walking,
    )
    start = p_pos.copy()
    t = 0.0
    push = np.zeros_like(p_pos)
    for _ in range(samples):
        for sub in range(substeps):
            yielding = moves.yield_left > t + 1e-9
            factor = np.where(yielding, moves.factor, 1.0)
            aside = np.where(yielding[..., None], moves.aside, 0.0)
            horizon = anticipation_horizons(moves.defy_left > t + 1e-9, crowd)
            _, direction = along_path(scene.robot_path, travelled)
            speed = robot.cruise_speed * safety_factor(r_pos, direction, p_pos, crowd.radius, robot)
            speed = np.where(moves.robot_d, speed, 0.0)
            r_vel = direction * speed[:, None]
            desired = desired_velocities(
                scene.flow,
                scene.resolution,
                scene.ped_target,
                p_pos,
                scene.ped_pref_speed,
                scene.ped_walking,
            )
            if sub == 0:  # avoidance is updated once per sample, as the world does (10 Hz)
                push = pedestrian_push(p_pos, desired, p_vel, crowd.radius, crowd) + robot_push(
                    p_pos, desired, r_pos, r_vel, robot_radius, crowd.radius, horizon, crowd
                )
            target = crowd_targets(desired, factor, aside, push, crowd)
            p_vel = relaxed_velocities(p_vel, target, scene.ped_walking, dt, crowd)
            half_l, half_w = robot.length / 2, robot.width / 2
            p_vel = keep_clear_of_robot(
                p_vel, p_pos, r_pos, r_vel, r_head, half_l, half_w, crowd.radius, dt
            )
            p_pos = p_pos + p_vel * dt
            travelled = travelled + speed * dt
            r_pos, _ = along_path(scene.robot_path, travelled)
            moving = speed > MOVING_SPEED
            r_head = np.where(moving, np.arctan2(direction[:, 1], direction[:, 0]), r_head)
            p_head = headings(p_vel, p_head)
            t += dt
        costs = charged_costs(r_pos, r_head, r_vel, p_pos, p_vel, p_head, opponents, scene, zones)
        robot_social = np.maximum(robot_social, costs[0].sum(axis=1))
        per_ped = np.maximum(per_ped, costs[0])
        into_robot = np.maximum(into_robot, costs[1])
        opp_social = np.maximum(opp_social, costs[2])
    robot_delay = tau - travelled / robot.cruise_speed
    opp_delay = np.zeros((n_rows, len(opponents)))
    for i, ped in enumerate(opponents):
        walk_speed = float(np.hypot(intended[ped, 0], intended[ped, 1]))
        if walk_speed > 1e-6:
            progress = (p_pos[:, ped] - start[:, ped]) @ (intended[ped] / walk_speed)
            opp_delay[:, i] = np.maximum(tau - progress / walk_speed, 0.0)
    return robot_social, per_ped, into_robot, opp_social, robot_delay, opp_delay


def charged_costs(
    r_pos: Array,
    r_head: Array,
    r_vel: Array,
    p_pos: Array,
    p_vel: Array,
    p_head: Array,
    opponents: list[int],
    scene: Any,
    zones: ZoneConfig,
) -> tuple[Array, Array, Array]:
    """Instantaneous charges: robot per pedestrian, pedestrian for the robot, opponents in all."""
    half_l, half_w = scene.robot.length / 2, scene.robot.width / 2
    radius = scene.crowd.radius
    gap = box_circle_distance(r_pos[:, None, :], r_head[:, None], half_l, half_w, p_pos, radius)
    to_robot = r_pos[:, None, :] - p_pos
    robot_pays = charged_cost(gap, p_head, p_vel, to_robot, r_vel[:, None, :], zones)
    ped_pays = charged_cost(
        gap, r_head[:, None], r_vel[:, None, :], -to_robot, p_vel, zones.robot_zones()
    )
    opp = np.zeros((len(r_pos), len(opponents)))
    for i, ped in enumerate(opponents):
        others = np.arange(scene.size) != ped
        o_pos, o_vel, o_head = p_pos[:, others], p_vel[:, others], p_head[:, others]
        me = p_pos[:, ped : ped + 1]
        g = circle_distance(o_pos, radius, me, radius)
        into_peds = charged_cost(g, o_head, o_vel, me - o_pos, p_vel[:, ped : ped + 1], zones)
        opp[:, i] = ped_pays[:, ped] + into_peds.sum(axis=1)
    return robot_pays, ped_pays, opp


# --- sim/keep_clear.py ---
KEEP_CLEAR_GAP = 0.05  # m a pedestrian keeps between itself and the robot's body


def box_gap_and_normal(
    box_pos: Array,
    box_heading: Array | float,
    half_length: float,
    half_width: float,
    pos: Array,
    radius: float,
) -> tuple[Array, Array]:
    """Edge gap from the robot's box to each circle, and the box's outward unit normal there.

    ``box_pos`` is ``(..., 2)`` and ``box_heading`` ``(...)``; ``pos`` is ``(..., N, 2)``.
    Inside the box the normal points out along the axis of least penetration.
    """
    heading = np.asarray(box_heading, dtype=np.float64)[..., None]
    c, s = np.cos(heading), np.sin(heading)
    disp = pos - box_pos[..., None, :]
    u = disp[..., 0] * c + disp[..., 1] * s
    v = -disp[..., 0] * s + disp[..., 1] * c
    out_u = u - np.clip(u, -half_length, half_length)
    out_v = v - np.clip(v, -half_width, half_width)
    dist = np.hypot(out_u, out_v)
    inside = dist < 1e-9
    pen_u, pen_v = half_length - np.abs(u), half_width - np.abs(v)
    along_u = pen_u < pen_v
    n_u = np.where(inside, np.where(along_u, np.sign(u), 0.0), out_u / np.maximum(dist, 1e-9))
    n_v = np.where(inside, np.where(along_u, 0.0, np.sign(v)), out_v / np.maximum(dist, 1e-9))
    gap: Array = np.where(inside, -np.minimum(pen_u, pen_v), dist) - radius
    normal: Array = np.stack([n_u * c - n_v * s, n_u * s + n_v * c], -1)
    return gap, normal


def keep_clear_of_robot(
    vel: Array,
    pos: Array,
    robot_pos: Array,
    robot_vel: Array,
    robot_heading: Array | float,
    half_length: float,
    half_width: float,
    radius: float,
    dt: float,
) -> Array:
    """Pedestrian velocities ``(..., N, 2)`` with the step into the robot's body taken out."""
    gap, normal = box_gap_and_normal(robot_pos, robot_heading, half_length, half_width, pos, radius)
    rel = vel - robot_vel[..., None, :]
    closing = -(rel[..., 0] * normal[..., 0] + rel[..., 1] * normal[..., 1])
    allowed = np.maximum(gap - KEEP_CLEAR_GAP, 0.0) / dt
    excess = np.maximum(closing - allowed, 0.0)
    kept: Array = vel + normal * excess[..., None]
    return kept


# --- sim/crowd_games.py ---


def sample_times(tau: float, samples: int) -> Array:
    times: Array = tau * np.arange(1, samples + 1) / samples
    return times


def pair_costs(
    pa: Array, pb: Array, va: Array, vb: Array, ha: Array, hb: Array, config: WorldConfig
) -> Array:
    """Social cost tables of pedestrian pair games by look-ahead (max over samples).

    C is the small adjustment the world then plays: walking on at ``crowd_yield_factor``
    of one's speed; D walking on.  Who enters pays (``sim.zones.charged_cost``).
    """
    zones, r = config.zones, config.crowd.radius
    times = sample_times(config.game.tau, config.game.samples)[:, None, None]
    tables = np.zeros((len(pa), 2, 2, 2))
    slow = config.crowd.crowd_yield_factor
    for x in (0, 1):
        for y in (0, 1):
            vel_a, vel_b = va * (1.0 if x else slow), vb * (1.0 if y else slow)
            a_t = pa[None] + times * vel_a[None]
            b_t = pb[None] + times * vel_b[None]
            gap = circle_distance(a_t, r, b_t, r)
            head_a, head_b = headings(vel_a, ha), headings(vel_b, hb)
            b_pays = charged_cost(gap, head_a[None], vel_a[None], b_t - a_t, vel_b[None], zones)
            a_pays = charged_cost(gap, head_b[None], vel_b[None], a_t - b_t, vel_a[None], zones)
            tables[:, 0, x, y] = a_pays.max(axis=0)
            tables[:, 1, x, y] = b_pays.max(axis=0)
    return tables

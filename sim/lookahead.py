"""Look-ahead of a game: roll every joint move out as the world will play it, and price it.

A pure function over a copy of the state (never a flag on the world's step).  The
roll-out integrates the very steering of ``sim.steering`` that the world's physics step
uses: pedestrians follow their routes with the same avoidance (of each other and of the
robot), a pedestrian's C is the same slow-down and step aside, the robot's D the same
plan with the same safety stop, its C standing still.  Roll-outs are vectorised over all
joint moves at once.  Costs are charged by the rule of ``sim.zones.charged_cost``: who
enters pays, in proportion to its own closing speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.config import CrowdConfig, RobotConfig, ZoneConfig
from sim.steering import (
    anticipation_horizons,
    crowd_targets,
    desired_velocities,
    pedestrian_push,
    relaxed_velocities,
    robot_push,
    safety_factor,
    step_aside,
)
from sim.zones import box_circle_distance, charged_cost, circle_distance

Array = NDArray[np.float64]
MOVING_SPEED = 0.05  # m/s; slower agents keep their last heading
DETECTION_COARSENING = 2  # the (D, D) test of conflict start/resolve samples every 2nd point


@dataclass(frozen=True)
class Scene:
    """What the look-ahead needs to know, copied out of the world."""

    robot_pos: Array  # (2,)
    robot_heading: float
    robot_path: Array  # (K, 2) polyline ahead of the robot, starting at robot_pos
    ped_pos: Array  # (N, 2)
    ped_vel: Array  # (N, 2)
    ped_heading: Array  # (N,) rad, kept when a pedestrian stands still
    ped_target: NDArray[np.int64]  # (N,) index of its shop or gate in ``flow``
    ped_pref_speed: Array  # (N,) m/s
    ped_walking: NDArray[np.bool_]  # (N,) False for dwelling shoppers
    ped_factor: Array  # (N,) share of its speed kept (below 1 while giving way)
    ped_aside: Array  # (N, 2) sideways velocity while giving way
    ped_yield_left: Array  # (N,) s of giving way still to come
    ped_defy_left: Array  # (N,) s of keeping its course against the robot still to come
    flow: NDArray[np.float32]  # (T, W, H, 2) route directions of the pedestrian grid
    resolution: float  # m per cell of ``flow``
    crowd: CrowdConfig
    robot: RobotConfig

    @property
    def size(self) -> int:
        return len(self.ped_pos)


@dataclass(frozen=True)
class JointMoves:
    """R joint moves: the robot's (True = D) and every pedestrian's giving-way plan."""

    robot_d: NDArray[np.bool_]  # (R,)
    factor: Array  # (R, N)
    aside: Array  # (R, N, 2)
    yield_left: Array  # (R, N) s
    defy_left: Array  # (R, N) s


@dataclass(frozen=True)
class Rollout:
    """Charged social costs (max over the samples) and time lost, per joint move."""

    robot_social: Array  # (R,) what the robot pays, summed over pedestrians
    robot_per_ped: Array  # (R, N) what the robot pays for each pedestrian's zones
    ped_into_robot: Array  # (R, N) what each pedestrian pays for the robot's zones
    opponent_social: Array  # (R, k) what each opponent pays in all
    robot_delay: Array  # (R,) s
    opponent_delay: Array  # (R, k) s


@dataclass(frozen=True)
class GameCosts:
    """Costs of every roll-out: robot moves × joint opponent moves."""

    combos: tuple[str, ...]  # e.g. ("C|CD", ...): robot move | opponents' moves
    robot_social: Array  # (R,)
    robot_delay: Array  # (R,) s lost in the roll-out
    opponent_social: Array  # (R, k)
    opponent_delay: Array  # (R, k)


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


def combinations(k: int) -> list[str]:
    """Joint moves of k opponents, first opponent's move first: "CC", "CD", "DC", "DD"."""
    return [
        "".join("D" if (code >> (k - 1 - i)) & 1 else "C" for i in range(k)) for code in range(2**k)
    ]


def joint_moves(scene: Scene, opponents: list[int], combos: list[str], tau: float) -> JointMoves:
    """The giving-way plans of every robot move × opponent combination (robot C rows first)."""
    rows = [(r, c) for r in "CD" for c in combos]
    n = scene.size
    factor = np.repeat(scene.ped_factor[None, :], len(rows), axis=0)
    aside = np.repeat(scene.ped_aside[None, :, :], len(rows), axis=0)
    left = np.repeat(scene.ped_yield_left[None, :], len(rows), axis=0)
    defy = np.repeat(scene.ped_defy_left[None, :], len(rows), axis=0)
    if opponents:
        aside_of = step_aside(
            scene.robot_pos,
            scene.robot_heading,
            scene.ped_pos[opponents],
            scene.crowd.step_aside_speed,
        )
        for r, (_, combo) in enumerate(rows):
            for i, ped in enumerate(opponents):
                yields = combo[i] == "C"
                factor[r, ped] = scene.crowd.yield_speed_factor if yields else 1.0
                aside[r, ped] = aside_of[i] if yields else 0.0
                left[r, ped] = tau if yields else 0.0
                defy[r, ped] = 0.0 if yields else tau
    robot_d = np.array([r == "D" for r, _ in rows])
    assert factor.shape == (len(rows), n)
    return JointMoves(robot_d, factor, aside, left, defy)


def roll_out(
    scene: Scene,
    moves: JointMoves,
    opponents: list[int],
    zones: ZoneConfig,
    tau: float,
    samples: int,
    substeps: int,
) -> Rollout:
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
    return Rollout(robot_social, per_ped, into_robot, opp_social, robot_delay, opp_delay)


def charged_costs(
    r_pos: Array,
    r_head: Array,
    r_vel: Array,
    p_pos: Array,
    p_vel: Array,
    p_head: Array,
    opponents: list[int],
    scene: Scene,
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


def price_rollouts(
    scene: Scene, opponents: list[int], zones: ZoneConfig, tau: float, samples: int, substeps: int
) -> GameCosts:
    """Social cost and delay of every joint move of the robot and its opponents."""
    combos = combinations(len(opponents))
    moves = joint_moves(scene, opponents, combos, tau)
    out = roll_out(scene, moves, opponents, zones, tau, samples, substeps)
    return GameCosts(
        combos=tuple(f"{r}|{c}" for r in "CD" for c in combos),
        robot_social=out.robot_social,
        robot_delay=out.robot_delay,
        opponent_social=out.opponent_social,
        opponent_delay=out.opponent_delay,
    )


def pair_dd_social(scene: Scene, zones: ZoneConfig, tau: float, samples: int) -> Array:
    """For each pedestrian of the scene: the social part of (D, D) in its game with the robot.

    Everyone walks on (the robot along its plan with its safety stop, the crowd along its
    routes with its avoidance); the value is the larger of what the robot is charged for
    entering the pedestrian's zones and what the pedestrian is charged for entering the
    robot's, max over the samples.  Non-zero starts a micro-conflict; zero again resolves
    it (DESIGN §2.5).  The same roll-out as a game's, at one step per sample.
    """
    if scene.size == 0:
        return np.zeros(0)
    moves = joint_moves(scene, [], [""], tau)
    samples = max(1, samples // DETECTION_COARSENING)
    dd = JointMoves(
        moves.robot_d[1:],
        moves.factor[1:],
        moves.aside[1:],
        moves.yield_left[1:],
        moves.defy_left[1:],
    )
    out = roll_out(scene, dd, [], zones, tau, samples, 1)
    value: Array = np.maximum(out.robot_per_ped[0], out.ped_into_robot[0])
    return value

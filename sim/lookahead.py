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
from sim.jit import flat_broadcast, jit
from sim.rollout import heading_at, integrate, path_at
from sim.steering import crowd_params, desired_velocities, robot_params, step_aside
from sim.zones import zone_array

Array = NDArray[np.float64]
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


@jit
def _headings_many(vx, vy, fallback):  # type: ignore[no-untyped-def]
    out = np.empty(vx.shape[0])
    for k in range(vx.shape[0]):
        out[k] = heading_at(vx[k], vy[k], fallback[k])
    return out


def headings(vel: Array, fallback: Array) -> Array:
    """Direction of motion, or the stored heading for agents standing still."""
    shape, (vx, vy, stored) = flat_broadcast(vel[..., 0], vel[..., 1], fallback)
    result: Array = _headings_many(vx, vy, stored).reshape(shape)
    return result


def polyline(path: Array) -> tuple[Array, Array, Array, Array, bool]:
    """A path as ``sim.rollout.path_at`` takes it: points, segments, lengths, cumulated, empty."""
    points = np.ascontiguousarray(path, dtype=np.float64)
    seg = np.diff(points, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate(([0.0], np.cumsum(seg_len)))
    return points, seg, seg_len, cum, bool(len(seg_len) == 0 or seg_len.sum() < 1e-9)


def along_path(path: Array, distances: Array) -> tuple[Array, Array]:
    """Points (and unit directions) at the given arc lengths along a polyline."""
    line = polyline(path)
    points, dirs = np.empty((len(distances), 2)), np.empty((len(distances), 2))
    for k, d in enumerate(np.asarray(distances, dtype=np.float64)):
        x, y, ux, uy = path_at(*line, d)
        points[k], dirs[k] = (x, y), (ux, uy)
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
    """Integrate every joint move for tau (samples × substeps steps) and charge the costs.

    Each step, as the world's: the robot follows its plan at its safety layer's speed (or
    stands, for C); the pedestrians walk their routes (slowed and stepping aside while
    they give way) with their avoidance of each other and of the robot, updated at the
    first step of every sample, relaxed toward that target.  After every sample the
    charges are taken (``sim.zones.charge``), and the maximum over samples is kept.  The
    loop is the compiled ``sim.rollout.integrate``.
    """
    crowd, robot = scene.crowd, scene.robot
    f64 = np.float64
    routes = (
        scene.flow,
        float(scene.resolution),
        np.ascontiguousarray(scene.ped_target, dtype=np.int64),
        np.ascontiguousarray(scene.ped_pref_speed, dtype=f64),
        np.ascontiguousarray(scene.ped_walking, dtype=np.bool_),
    )
    start = (np.ascontiguousarray(scene.robot_pos, dtype=f64), float(scene.robot_heading))
    pedestrians = (
        np.ascontiguousarray(scene.ped_pos, dtype=f64).reshape(-1, 2),
        np.ascontiguousarray(scene.ped_vel, dtype=f64).reshape(-1, 2),
        np.ascontiguousarray(scene.ped_heading, dtype=f64),
    )
    joint = (
        np.ascontiguousarray(moves.robot_d, dtype=np.bool_),
        np.ascontiguousarray(moves.factor, dtype=f64),
        np.ascontiguousarray(moves.aside, dtype=f64),
        np.ascontiguousarray(moves.yield_left, dtype=f64),
        np.ascontiguousarray(moves.defy_left, dtype=f64),
    )
    params = (
        float(crowd.radius),
        crowd_params(crowd),
        robot_params(robot),
        zone_array(zones),
        zone_array(zones.robot_zones()),
    )
    robot_social, per_ped, into_robot, opp_social, travelled, p_pos = integrate(
        routes,
        polyline(scene.robot_path),
        start,
        pedestrians,
        joint,
        np.asarray(opponents, dtype=np.int64),
        float(tau),
        int(samples),
        int(substeps),
        params,
    )
    intended = desired_velocities(
        scene.flow,
        scene.resolution,
        scene.ped_target,
        scene.ped_pos,
        scene.ped_pref_speed,
        scene.ped_walking,
    )
    robot_delay = tau - travelled / robot.cruise_speed
    opp_delay = np.zeros((len(travelled), len(opponents)))
    for i, ped in enumerate(opponents):
        walk_speed = float(np.hypot(intended[ped, 0], intended[ped, 1]))
        if walk_speed > 1e-6:
            progress = (p_pos[:, ped] - scene.ped_pos[ped]) @ (intended[ped] / walk_speed)
            opp_delay[:, i] = np.maximum(tau - progress / walk_speed, 0.0)
    return Rollout(robot_social, per_ped, into_robot, opp_social, robot_delay, opp_delay)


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

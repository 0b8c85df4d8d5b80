"""Kinematic look-ahead of a game: predict the players over tau and price every joint move.

A pure function over a copy of the state (never a flag on the world's step).  Roll-outs
are vectorised: all joint moves × all samples × all nearby pedestrians at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.config import ZoneConfig
from sim.zones import box_circle_distance, circle_distance, intrusion_cost

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Scene:
    """What the look-ahead needs to know, copied out of the world."""

    robot_pos: Array  # (2,)
    robot_heading: float
    robot_path: Array  # (K, 2) polyline ahead of the robot, starting at robot_pos
    robot_speed: float  # m/s when it plays D
    robot_half_length: float
    robot_half_width: float
    ped_pos: Array  # (N, 2)
    ped_vel: Array  # (N, 2) current velocity (non-players are extrapolated with it)
    ped_intent: Array  # (N, 2) velocity a pedestrian has when it plays D
    ped_heading: Array  # (N,) rad, kept when a pedestrian stands still
    ped_radius: float


def headings(vel: Array, fallback: Array) -> Array:
    """Direction of motion, or the stored heading for agents standing still."""
    moving = np.hypot(vel[..., 0], vel[..., 1]) > 0.05
    result: Array = np.where(moving, np.arctan2(vel[..., 1], vel[..., 0]), fallback)
    return result


def sample_times(tau: float, samples: int) -> Array:
    times: Array = tau * np.arange(1, samples + 1) / samples
    return times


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
    return points, dirs


def robot_rollout(scene: Scene, move: str, times: Array) -> tuple[Array, Array, Array]:
    """Robot positions (S,2), headings (S,) and velocities (S,2) under its move."""
    n = len(times)
    if move == "C":
        pos = np.repeat(scene.robot_pos[None, :], n, axis=0)
        return pos, np.full(n, scene.robot_heading), np.zeros((n, 2))
    pos, dirs = along_path(scene.robot_path, scene.robot_speed * times)
    moving = np.hypot(dirs[:, 0], dirs[:, 1]) > 0
    heading = np.where(moving, np.arctan2(dirs[:, 1], dirs[:, 0]), scene.robot_heading)
    return pos, heading, dirs * scene.robot_speed


@dataclass(frozen=True)
class GameCosts:
    """Costs of every roll-out: robot moves × joint opponent moves."""

    combos: tuple[str, ...]  # e.g. ("C|CD", ...): robot move | opponents' moves
    robot_social: Array  # (R,)
    robot_delay: Array  # (R,) s lost in the roll-out
    opponent_social: Array  # (R, k)
    opponent_delay: Array  # (R, k)


def price_rollouts(
    scene: Scene, opponents: list[int], zones: ZoneConfig, tau: float, samples: int
) -> GameCosts:
    """Social cost (max over samples) and delay of every joint move of robot and opponents."""
    k = len(opponents)
    times = sample_times(tau, samples)
    combos: list[str] = []
    rob_soc, rob_delay, opp_soc, opp_delay = [], [], [], []
    for robot_move in ("C", "D"):
        r_pos, r_head, r_vel = robot_rollout(scene, robot_move, times)
        for code in range(2**k):
            moves = "".join("D" if (code >> (k - 1 - i)) & 1 else "C" for i in range(k))
            combos.append(f"{robot_move}|{moves}")
            vel = scene.ped_vel.copy()
            for i, ped in enumerate(opponents):
                vel[ped] = scene.ped_intent[ped] if moves[i] == "D" else 0.0
            p_pos = scene.ped_pos[None, :, :] + times[:, None, None] * vel[None, :, :]
            rp, rh, rv, pp, stop = _freeze_at_contact(scene, opponents, r_pos, r_head, r_vel, p_pos)
            soc_r, soc_o = _social_costs(scene, opponents, rp, rh, rv, pp, vel, zones)
            rob_soc.append(soc_r)
            opp_soc.append(soc_o)
            travelled_r = scene.robot_speed * (times[stop] if robot_move == "D" else 0.0)
            rob_delay.append(tau - travelled_r / max(scene.robot_speed, 1e-9))
            opp_delay.append(np.array([tau - (times[stop] if m == "D" else 0.0) for m in moves]))
    return GameCosts(
        combos=tuple(combos),
        robot_social=np.array(rob_soc),
        robot_delay=np.array(rob_delay),
        opponent_social=np.array(opp_soc).reshape(len(combos), k),
        opponent_delay=np.array(opp_delay).reshape(len(combos), k),
    )


def _freeze_at_contact(
    scene: Scene, opponents: list[int], r_pos: Array, r_head: Array, r_vel: Array, p_pos: Array
) -> tuple[Array, Array, Array, Array, int]:
    """Stop the roll-out at the first sample where the robot touches an opponent."""
    gaps = box_circle_distance(
        r_pos[:, None, :],
        r_head[:, None],
        scene.robot_half_length,
        scene.robot_half_width,
        p_pos[:, opponents, :],
        scene.ped_radius,
    )
    touching = np.nonzero((gaps <= 0.0).any(axis=1))[0]
    if len(touching) == 0:
        return r_pos, r_head, r_vel, p_pos, len(r_pos) - 1
    s = int(touching[0])
    n = len(r_pos)
    idx = np.minimum(np.arange(n), s)
    return r_pos[idx], r_head[idx], r_vel[idx], p_pos[idx], s


def _social_costs(
    scene: Scene,
    opponents: list[int],
    r_pos: Array,
    r_head: Array,
    r_vel: Array,
    p_pos: Array,
    p_vel: Array,
    zones: ZoneConfig,
) -> tuple[float, Array]:
    """Robot's and each opponent's social cost, max over the samples."""
    ped_heading = headings(p_vel, scene.ped_heading)
    gap = box_circle_distance(
        r_pos[:, None, :],
        r_head[:, None],
        scene.robot_half_length,
        scene.robot_half_width,
        p_pos,
        scene.ped_radius,
    )  # (S, N)
    to_robot = r_pos[:, None, :] - p_pos  # from each pedestrian to the robot
    robot_pays = intrusion_cost(gap, ped_heading[None, :], p_vel[None, :, :], to_robot, zones)
    robot_social = float(robot_pays.sum(axis=1).max())
    opp_social = np.zeros(len(opponents))
    for i, ped in enumerate(opponents):
        into_robot = intrusion_cost(gap[:, ped], r_head, r_vel, p_pos[:, ped, :] - r_pos, zones)
        others = np.arange(len(scene.ped_pos)) != ped
        o_pos = p_pos[:, others, :]
        g = circle_distance(o_pos, scene.ped_radius, p_pos[:, ped : ped + 1, :], scene.ped_radius)
        into_peds = intrusion_cost(
            g,
            ped_heading[None, others],
            p_vel[None, others, :],
            p_pos[:, ped : ped + 1, :] - o_pos,
            zones,
        ).sum(axis=1)
        opp_social[i] = float((into_robot + into_peds).max())
    return robot_social, opp_social


def pair_dd_social(
    scene: Scene, candidates: NDArray[np.int64], zones: ZoneConfig, tau: float, samples: int
) -> Array:
    """For each candidate pedestrian: the social part of (D, D) in its pair game with the robot.

    Both walk on (robot along its plan, pedestrian at its intended velocity); the value is
    the larger of what the robot pays for entering the pedestrian's zones and what the
    pedestrian pays for entering the robot's, max over the samples.  Non-zero starts a
    micro-conflict; zero again for every opponent resolves it (DESIGN §2.5).
    """
    if len(candidates) == 0:
        return np.zeros(0)
    times = sample_times(tau, samples)
    r_pos, r_head, r_vel = robot_rollout(scene, "D", times)
    vel = scene.ped_intent[candidates]
    p_pos = scene.ped_pos[candidates][None, :, :] + times[:, None, None] * vel[None, :, :]
    gap = box_circle_distance(
        r_pos[:, None, :],
        r_head[:, None],
        scene.robot_half_length,
        scene.robot_half_width,
        p_pos,
        scene.ped_radius,
    )
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    robot_pays = intrusion_cost(
        gap, heading[None, :], vel[None, :, :], r_pos[:, None, :] - p_pos, zones
    )
    ped_pays = intrusion_cost(
        gap, r_head[:, None], r_vel[:, None, :], p_pos - r_pos[:, None, :], zones
    )
    value: Array = np.maximum(robot_pays.max(axis=0), ped_pays.max(axis=0))
    return value

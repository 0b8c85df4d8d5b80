"""The look-ahead's roll-out loop, compiled: every joint move integrated with the world's steering.

``integrate`` is ``sim.lookahead.roll_out``'s inner loop as one kernel.  It calls the
steering kernels of ``sim.steering``, the keep-clear rule of ``sim.keep_clear`` and the
charging rule of ``sim.zones`` that the world's step and metrics call, in the same order
and with the same arithmetic as the numpy it replaces (its sums follow numpy's pairwise
order), so a roll-out gives the same bits whichever way it is run, and priced stays
played (DESIGN §2.5a).
"""

from __future__ import annotations

import math

import numpy as np

from sim.jit import jit
from sim.keep_clear import keep_clear_at
from sim.steering import (
    crowd_of,
    crowd_target_at,
    desired_row,
    pedestrian_push_row,
    relaxed_at,
    robot_of,
    robot_push_row,
    safety_at,
)
from sim.zones import box_circle_gap, charge, zones_of

MOVING_SPEED = 0.05  # m/s; slower agents keep their last heading
PAIRWISE_BLOCK = 128  # numpy's block size of pairwise summation


def heading_of(vx, vy, fallback):  # type: ignore[no-untyped-def]
    """Direction of motion, or ``fallback`` (the stored heading) for an agent standing still."""
    return math.atan2(vy, vx) if math.hypot(vx, vy) > MOVING_SPEED else fallback


heading_at = jit(heading_of)


@jit
def numpy_sum(values):  # type: ignore[no-untyped-def]
    """Sum of a contiguous 1-d array in numpy's order (8 accumulators, pairwise blocks)."""
    n = values.shape[0]
    if n < 8:
        total = 0.0
        for i in range(n):
            total += values[i]
        return total
    if n <= PAIRWISE_BLOCK:
        acc = values[:8].copy()
        i = 8
        while i < n - n % 8:
            for j in range(8):
                acc[j] += values[i + j]
            i += 8
        total = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
        while i < n:
            total += values[i]
            i += 1
        return total
    half = n // 2
    half -= half % 8
    return numpy_sum(values[:half]) + numpy_sum(values[half:])


@jit
def path_at(path, seg, seg_len, cum, degenerate, distance):  # type: ignore[no-untyped-def]
    """Point and unit direction at arc length ``distance`` along a polyline (x, y, ux, uy).

    ``seg``, ``seg_len`` and ``cum`` are the polyline's segments, their lengths and the
    cumulative length from 0; a ``degenerate`` path (no length) stays at its first point.
    """
    if degenerate:
        return path[0, 0], path[0, 1], 0.0, 0.0
    end = cum[cum.shape[0] - 1]
    d = min(max(distance, 0.0), end)
    idx = min(max(np.searchsorted(cum, d, side="right") - 1, 0), seg_len.shape[0] - 1)
    length = max(seg_len[idx], 1e-12)
    frac = (d - cum[idx]) / length
    x, y = path[idx, 0] + seg[idx, 0] * frac, path[idx, 1] + seg[idx, 1] * frac
    if d >= end - 1e-9:
        return x, y, 0.0, 0.0
    return x, y, seg[idx, 0] / length, seg[idx, 1] / length


@jit
def integrate(  # type: ignore[no-untyped-def]
    routes, robot_path, start, pedestrians, moves, opponents, tau, samples, substeps, params
):
    """Roll every joint move (row) out for tau and charge it; see ``sim.lookahead.roll_out``.

    ``routes`` = (flow, resolution, target, pref_speed, walking); ``robot_path`` =
    (path, seg, seg_len, cum, degenerate); ``start`` = (robot_pos, robot_heading);
    ``pedestrians`` = (pos, vel, heading); ``moves`` = (robot_d, factor, aside,
    yield_left, defy_left); ``params`` = (radius, crowd, robot, zones, robot_zones).
    Returns the per-row maxima over samples of the robot's summed and per-pedestrian
    charges, the pedestrians' charges for the robot's zones and the opponents' in all,
    the robot's distance travelled and the pedestrians' final positions.
    """
    flow, resolution, target, pref_speed, walking = routes
    path, seg, seg_len, cum, degenerate = robot_path
    robot_d, factor, aside, yield_left, defy_left = moves
    radius = params[0]
    c, r, zp, zr = (
        crowd_of(params[1]),
        robot_of(params[2]),
        zones_of(params[3]),
        zones_of(params[4]),
    )
    n_rows, n = factor.shape
    dt = tau / (samples * substeps)
    robot_radius = r.length / 2
    half_l, half_w = r.length / 2, r.width / 2
    robot_social = np.zeros(n_rows)
    per_ped = np.zeros((n_rows, n))
    into_robot = np.zeros((n_rows, n))
    opp_social = np.zeros((n_rows, opponents.shape[0]))
    travelled_all = np.zeros(n_rows)
    final_pos = np.empty((n_rows, n, 2))
    desired = np.empty((n, 2))
    push = np.zeros((n, 2))
    from_robot = np.empty((n, 2))
    horizon = np.empty(n)
    robot_pays = np.empty(n)
    ped_pays = np.empty(n)
    into_peds = np.empty(max(n - 1, 0))
    r_pos = np.empty(2)
    r_vel = np.zeros(2)
    direction = np.empty(2)
    for row in range(n_rows):
        p_pos, p_vel, p_head = pedestrians[0].copy(), pedestrians[1].copy(), pedestrians[2].copy()
        r_pos[0], r_pos[1] = start[0][0], start[0][1]
        r_head = start[1]
        travelled = 0.0
        t = 0.0
        for _ in range(samples):
            for sub in range(substeps):
                _, _, direction[0], direction[1] = path_at(
                    path, seg, seg_len, cum, degenerate, travelled
                )
                speed = r.cruise_speed * safety_at(r_pos, direction, p_pos, radius, r)
                if not robot_d[row]:
                    speed = 0.0
                r_vel[0], r_vel[1] = direction[0] * speed, direction[1] * speed
                desired_row(flow, resolution, target, p_pos, pref_speed, walking, desired)
                if sub == 0:  # avoidance is updated once per sample, as the world does (10 Hz)
                    for i in range(n):
                        defiant = defy_left[row, i] > t + 1e-9
                        horizon[i] = c.defiant_anticipation if defiant else c.anticipation_time
                    pedestrian_push_row(p_pos, desired, p_vel, radius, np.inf, c, push)
                    robot_push_row(
                        p_pos, desired, r_pos, r_vel, robot_radius, radius, horizon, c, from_robot
                    )
                    for i in range(n):
                        push[i, 0] += from_robot[i, 0]
                        push[i, 1] += from_robot[i, 1]
                head_c, head_s = math.cos(r_head), math.sin(r_head)
                for i in range(n):
                    yielding = yield_left[row, i] > t + 1e-9
                    tx, ty = crowd_target_at(
                        desired[i, 0],
                        desired[i, 1],
                        factor[row, i] if yielding else 1.0,
                        aside[row, i, 0] if yielding else 0.0,
                        aside[row, i, 1] if yielding else 0.0,
                        push[i, 0],
                        push[i, 1],
                        c.relaxation_time,
                    )
                    vx, vy = relaxed_at(p_vel[i, 0], p_vel[i, 1], tx, ty, walking[i], dt, c)
                    vx, vy = keep_clear_at(
                        vx, vy, p_pos[i, 0], p_pos[i, 1], r_pos, r_vel,
                        head_c, head_s, half_l, half_w, radius, dt,
                    )  # fmt: skip
                    p_vel[i, 0], p_vel[i, 1] = vx, vy
                    p_pos[i, 0], p_pos[i, 1] = p_pos[i, 0] + vx * dt, p_pos[i, 1] + vy * dt
                    p_head[i] = heading_at(vx, vy, p_head[i])
                travelled = travelled + speed * dt
                r_pos[0], r_pos[1], _, _ = path_at(path, seg, seg_len, cum, degenerate, travelled)
                if speed > MOVING_SPEED:
                    r_head = math.atan2(direction[1], direction[0])
                t += dt
            for i in range(n):
                gap = box_circle_gap(
                    r_pos[0], r_pos[1], r_head, half_l, half_w, p_pos[i, 0], p_pos[i, 1], radius
                )
                tx, ty = r_pos[0] - p_pos[i, 0], r_pos[1] - p_pos[i, 1]
                robot_pays[i] = charge(
                    gap, p_head[i], p_vel[i, 0], p_vel[i, 1], tx, ty, r_vel[0], r_vel[1], zp
                )
                ped_pays[i] = charge(
                    gap, r_head, r_vel[0], r_vel[1], -tx, -ty, p_vel[i, 0], p_vel[i, 1], zr
                )
                per_ped[row, i] = max(per_ped[row, i], robot_pays[i])
                into_robot[row, i] = max(into_robot[row, i], ped_pays[i])
            robot_social[row] = max(robot_social[row], numpy_sum(robot_pays))
            for q in range(opponents.shape[0]):
                me = opponents[q]
                m = 0
                for j in range(n):
                    if j == me:
                        continue
                    dx, dy = p_pos[me, 0] - p_pos[j, 0], p_pos[me, 1] - p_pos[j, 1]
                    g = math.hypot(dx, dy) - radius - radius
                    into_peds[m] = charge(
                        g,
                        p_head[j],
                        p_vel[j, 0],
                        p_vel[j, 1],
                        dx,
                        dy,
                        p_vel[me, 0],
                        p_vel[me, 1],
                        zp,
                    )
                    m += 1
                opp_social[row, q] = max(opp_social[row, q], ped_pays[me] + numpy_sum(into_peds))
        travelled_all[row] = travelled
        final_pos[row] = p_pos
    return robot_social, per_ped, into_robot, opp_social, travelled_all, final_pos

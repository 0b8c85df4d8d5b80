"""Pedestrians do not walk into the robot: the last check on their velocity (DESIGN §2.5a).

Avoidance forces make pedestrians walk around the robot; in a dense crowd their route,
their neighbours and the noise can still add up to a step into its body.  People do not
do that — they stop short or slide past — so the part of a pedestrian's velocity that
would close the gap to the robot's box below ``KEEP_CLEAR_GAP`` within the step is
removed, leaving the sliding part.  The world's step and the look-ahead's roll-outs both
apply it (priced = played).  Arrays may carry leading batch axes (one per roll-out).
The rule is a compiled kernel for one pedestrian (``keep_clear_at``), behind the array
functions.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sim.jit import fitted, jit

Array = NDArray[np.float64]
KEEP_CLEAR_GAP = 0.05  # m a pedestrian keeps between itself and the robot's body


@jit
def box_gap_and_normal_at(bx, by, c, s, half_length, half_width, px, py, radius):  # type: ignore[no-untyped-def]
    """``box_gap_and_normal`` for one circle, the box's heading as its cosine and sine."""
    dx, dy = px - bx, py - by
    u = dx * c + dy * s
    v = -dx * s + dy * c
    out_u = u - min(max(u, -half_length), half_length)
    out_v = v - min(max(v, -half_width), half_width)
    dist = math.hypot(out_u, out_v)
    pen_u, pen_v = half_length - abs(u), half_width - abs(v)
    if dist < 1e-9:  # inside: out along the axis of least penetration
        if pen_u < pen_v:
            n_u, n_v = (1.0 if u > 0 else -1.0 if u < 0 else 0.0), 0.0
        else:
            n_u, n_v = 0.0, (1.0 if v > 0 else -1.0 if v < 0 else 0.0)
        gap = -min(pen_u, pen_v) - radius
    else:
        n_u, n_v = out_u / max(dist, 1e-9), out_v / max(dist, 1e-9)
        gap = dist - radius
    return gap, n_u * c - n_v * s, n_u * s + n_v * c


@jit
def keep_clear_at(vx, vy, px, py, robot, robot_vel, c, s, half_length, half_width, radius, dt):  # type: ignore[no-untyped-def]
    """``keep_clear_of_robot`` for one pedestrian: its velocity x and y."""
    gap, nx, ny = box_gap_and_normal_at(
        robot[0], robot[1], c, s, half_length, half_width, px, py, radius
    )
    closing = -((vx - robot_vel[0]) * nx + (vy - robot_vel[1]) * ny)
    allowed = max(gap - KEEP_CLEAR_GAP, 0.0) / dt
    excess = max(closing - allowed, 0.0)
    return vx + nx * excess, vy + ny * excess


@jit
def _box_rows(box, heading, half_length, half_width, pos, radius):  # type: ignore[no-untyped-def]
    gap = np.empty(pos.shape[:2])
    normal = np.empty(pos.shape)
    for r in range(pos.shape[0]):
        c, s = math.cos(heading[r]), math.sin(heading[r])
        for i in range(pos.shape[1]):
            gap[r, i], normal[r, i, 0], normal[r, i, 1] = box_gap_and_normal_at(
                box[r, 0],
                box[r, 1],
                c,
                s,
                half_length,
                half_width,
                pos[r, i, 0],
                pos[r, i, 1],
                radius,
            )
    return gap, normal


@jit
def _keep_clear_rows(vel, pos, robot, robot_vel, heading, half_length, half_width, radius, dt):  # type: ignore[no-untyped-def]
    out = np.empty_like(vel)
    for r in range(vel.shape[0]):
        c, s = math.cos(heading[r]), math.sin(heading[r])
        for i in range(vel.shape[1]):
            out[r, i, 0], out[r, i, 1] = keep_clear_at(
                vel[r, i, 0], vel[r, i, 1], pos[r, i, 0], pos[r, i, 1], robot[r], robot_vel[r],
                c, s, half_length, half_width, radius, dt,
            )  # fmt: skip
    return out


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
    lead = np.broadcast_shapes(box_pos.shape[:-1], np.shape(box_heading), pos.shape[:-2])
    rows = math.prod(lead)
    n = pos.shape[-2]
    gap, normal = _box_rows(
        fitted(box_pos, (*lead, 2)).reshape(rows, 2),
        fitted(box_heading, lead).reshape(rows),
        float(half_length),
        float(half_width),
        fitted(pos, (*lead, n, 2)).reshape(rows, n, 2),
        float(radius),
    )
    return gap.reshape((*lead, n)), normal.reshape((*lead, n, 2))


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
    lead = vel.shape[:-2]
    rows, n = math.prod(lead), vel.shape[-2]
    kept: Array = _keep_clear_rows(
        fitted(vel, vel.shape).reshape(rows, n, 2),
        fitted(pos, vel.shape).reshape(rows, n, 2),
        fitted(robot_pos, (*lead, 2)).reshape(rows, 2),
        fitted(robot_vel, (*lead, 2)).reshape(rows, 2),
        fitted(robot_heading, lead).reshape(rows),
        float(half_length),
        float(half_width),
        float(radius),
        float(dt),
    ).reshape(vel.shape)
    return kept

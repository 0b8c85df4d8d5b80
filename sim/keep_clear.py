"""Pedestrians do not walk into the robot: the last check on their velocity (DESIGN §2.5a).

Avoidance forces make pedestrians walk around the robot; in a dense crowd their route,
their neighbours and the noise can still add up to a step into its body.  People do not
do that — they stop short or slide past — so the part of a pedestrian's velocity that
would close the gap to the robot's box below ``KEEP_CLEAR_GAP`` within the step is
removed, leaving the sliding part.  The world's step and the look-ahead's roll-outs both
apply it (priced = played).  Arrays may carry leading batch axes (one per roll-out).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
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

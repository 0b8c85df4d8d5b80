"""Social zones: physical contact, oriented personal space, movement cone (DESIGN §2.3).

All functions are vectorised over numpy arrays and broadcast.  ``a`` owns the zone and
``b`` is the intruder who pays the cost of entering it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sim.config import ZoneConfig

Array = NDArray[np.float64]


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

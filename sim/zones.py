"""Social zones: physical contact, oriented personal space, movement cone (DESIGN §2.3).

``a`` owns the zone and ``b`` is the intruder who pays the cost of entering it.  Each
term is written once, for one pair of scalars, and compiled twice (``sim.jit``): as a
numpy ufunc behind the array functions below (they broadcast), and as a kernel that the
look-ahead's compiled roll-out calls (``charge``).  So the world's metrics, the conflict
test, the crowd's games and the look-ahead all charge by the very same code.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from sim.config import ZoneConfig
from sim.jit import flat_broadcast, jit, ufunc

Array = NDArray[np.float64]


class ZoneParams(NamedTuple):
    """A ``ZoneConfig``'s numbers as the compiled kernels take them (all float)."""

    personal_distance: float
    social_distance: float
    rear_factor: float
    contact_cost: float
    personal_cost: float
    cone_cost: float
    cone_time: float
    cone_cos_half_angle: float
    cone_min_speed: float
    full_charge_speed: float
    standing_share: float


@lru_cache(maxsize=64)
def zone_params(zones: ZoneConfig) -> ZoneParams:
    return ZoneParams(
        float(zones.personal_distance),
        float(zones.social_distance),
        float(zones.rear_factor),
        float(zones.contact_cost),
        float(zones.personal_cost),
        float(zones.cone_cost),
        float(zones.cone_time),
        float(np.cos(zones.cone_half_angle)),
        float(zones.cone_min_speed),
        float(zones.full_charge_speed),
        float(zones.standing_share),
    )


def _box_circle_gap(bx, by, heading, half_length, half_width, cx, cy, radius):  # type: ignore[no-untyped-def]
    dx, dy = cx - bx, cy - by
    c, s = math.cos(heading), math.sin(heading)
    u = dx * c + dy * s
    v = -dx * s + dy * c
    du = abs(u) - half_length
    dv = abs(v) - half_width
    outside = math.hypot(max(du, 0.0), max(dv, 0.0))
    inside = min(max(du, dv), 0.0)
    return outside + inside - radius


def _rear_stretch(heading, dx, dy, rear_factor):  # type: ignore[no-untyped-def]
    norm = math.hypot(dx, dy)
    along = dx * math.cos(heading) + dy * math.sin(heading)
    cos_theta = along / max(norm, 1e-9) if norm > 1e-9 else 1.0
    return 1.0 + (rear_factor - 1.0) * max(0.0, -cos_theta)


def _contact(gap, contact_cost):  # type: ignore[no-untyped-def]
    return contact_cost if gap <= 0.0 else 0.0


def _personal_space(distance, personal_distance, social_distance, personal_cost):  # type: ignore[no-untyped-def]
    d = max(distance, 0.0)
    r_p, r_s, c = personal_distance, social_distance, personal_cost
    if d <= r_p:
        return c * (1.0 - 0.5 * d / r_p)
    if d < r_s:
        return 0.5 * c * (r_s - d) / (r_s - r_p)
    return 0.0


def _movement_cone(avx, avy, dx, dy, cone_time, cos_half_angle, cone_cost, min_speed):  # type: ignore[no-untyped-def]
    speed = math.hypot(avx, avy)
    radius = cone_time * speed
    dist = math.hypot(dx, dy)
    along = (dx * avx + dy * avy) / max(speed, 1e-9)
    if speed > min_speed and dist < radius and along >= dist * cos_half_angle:
        return cone_cost * (1.0 - dist / max(radius, 1e-9))
    return 0.0


def _entering_share(bvx, bvy, dx, dy, full_charge_speed, standing_share):  # type: ignore[no-untyped-def]
    dist = math.hypot(dx, dy)
    closing = (bvx * dx + bvy * dy) / max(dist, 1e-9)
    moving = min(max(closing / full_charge_speed, 0.0), 1.0)
    return standing_share + (1.0 - standing_share) * moving


box_circle_gap = jit(_box_circle_gap)
rear_stretch_at = jit(_rear_stretch)
contact_at = jit(_contact)
personal_space_at = jit(_personal_space)
movement_cone_at = jit(_movement_cone)
entering_share_at = jit(_entering_share)


def _intrusion(  # type: ignore[no-untyped-def]
    gap,
    heading,
    avx,
    avy,
    dx,
    dy,
    r_p,
    r_s,
    rear,
    c_contact,
    c_personal,
    c_cone,
    t_cone,
    cos_half,
    v_min,
):
    oriented = gap * rear_stretch_at(heading, dx, dy, rear)
    return (
        contact_at(gap, c_contact)
        + personal_space_at(oriented, r_p, r_s, c_personal)
        + movement_cone_at(avx, avy, dx, dy, t_cone, cos_half, c_cone, v_min)
    )


intrusion_at = jit(_intrusion)


def _charged(  # type: ignore[no-untyped-def]
    gap, heading, avx, avy, dx, dy, bvx, bvy,
    r_p, r_s, rear, c_contact, c_personal, c_cone, t_cone, cos_half, v_min, v_full, standing,
):  # fmt: skip
    intrusion = intrusion_at(
        gap, heading, avx, avy, dx, dy, r_p, r_s, rear, c_contact, c_personal, c_cone, t_cone,
        cos_half, v_min,
    )  # fmt: skip
    return intrusion * entering_share_at(bvx, bvy, -dx, -dy, v_full, standing)


charged_at = jit(_charged)


@lru_cache(maxsize=64)
def zone_array(zones: ZoneConfig) -> Array:
    """``zone_params`` as the float64 array the compiled kernels take (see ``zones_of``)."""
    return np.array(zone_params(zones))


@jit
def zones_of(p):  # type: ignore[no-untyped-def]
    return ZoneParams(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10])


@jit
def charge(gap, heading, avx, avy, dx, dy, bvx, bvy, z):  # type: ignore[no-untyped-def]
    """What b is charged for its place in a's zones (``z`` a ``ZoneParams``): one pair."""
    return charged_at(
        gap, heading, avx, avy, dx, dy, bvx, bvy, z.personal_distance, z.social_distance,
        z.rear_factor, z.contact_cost, z.personal_cost, z.cone_cost, z.cone_time,
        z.cone_cos_half_angle, z.cone_min_speed, z.full_charge_speed, z.standing_share,
    )  # fmt: skip


@jit
def _box_circle_many(bx, by, heading, half_length, half_width, cx, cy, radius):  # type: ignore[no-untyped-def]
    out = np.empty(bx.shape[0])
    for k in range(bx.shape[0]):
        out[k] = box_circle_gap(
            bx[k], by[k], heading[k], half_length, half_width, cx[k], cy[k], radius
        )
    return out


@jit
def _charged_many(gap, heading, avx, avy, dx, dy, bvx, bvy, zone_values):  # type: ignore[no-untyped-def]
    z = zones_of(zone_values)
    out = np.empty(gap.shape[0])
    for k in range(gap.shape[0]):
        out[k] = charge(gap[k], heading[k], avx[k], avy[k], dx[k], dy[k], bvx[k], bvy[k], z)
    return out


_rear_stretch_u = ufunc(4)(_rear_stretch)
_contact_u = ufunc(2)(_contact)
_personal_space_u = ufunc(4)(_personal_space)
_movement_cone_u = ufunc(8)(_movement_cone)
_entering_share_u = ufunc(6)(_entering_share)
_intrusion_u = ufunc(15)(_intrusion)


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
    shape, (bx, by, heading, cx, cy) = flat_broadcast(
        box_pos[..., 0], box_pos[..., 1], box_heading, circle_pos[..., 0], circle_pos[..., 1]
    )
    gap: Array = _box_circle_many(
        bx, by, heading, float(half_length), float(half_width), cx, cy, float(radius)
    ).reshape(shape)
    return gap


def rear_stretch(a_heading: Array | float, disp_ab: Array, rear_factor: float) -> Array:
    """Factor applied to distances behind ``a``: 1 ahead and abeam, ``rear_factor`` right behind.

    ``d' = d · (1 + (k − 1) · max(0, −cos θ))`` with θ the angle between a's heading and
    the direction from a to b, so the personal space reaches further in front.
    """
    stretch: Array = _rear_stretch_u(a_heading, disp_ab[..., 0], disp_ab[..., 1], rear_factor)
    return stretch


def contact_cost(gap: Array, zones: ZoneConfig) -> Array:
    """``c_contact`` where bodies touch or overlap."""
    cost: Array = _contact_u(gap, zones.contact_cost)
    return cost


def personal_space_cost(distance: Array, zones: ZoneConfig) -> Array:
    """Linear fall-off: c at d=0, c/2 at the personal distance, 0 at the social distance."""
    z = zone_params(zones)
    cost: Array = _personal_space_u(
        distance, z.personal_distance, z.social_distance, z.personal_cost
    )
    return cost


def movement_cone_cost(a_vel: Array, disp_ab: Array, zones: ZoneConfig) -> Array:
    """``c_cone · (1 − dist/radius)`` when b's centre lies in a's movement cone.

    The cone is a circular sector with apex at a, axis along a's velocity, radius
    ``cone_time · |v_a|`` and half-angle ``cone_half_angle``; it exists only while a moves
    faster than ``cone_min_speed``.
    """
    z = zone_params(zones)
    cost: Array = _movement_cone_u(
        a_vel[..., 0], a_vel[..., 1], disp_ab[..., 0], disp_ab[..., 1],
        z.cone_time, z.cone_cos_half_angle, z.cone_cost, z.cone_min_speed,
    )  # fmt: skip
    return cost


def intrusion_cost(
    gap: Array, a_heading: Array | float, a_vel: Array, disp_ab: Array, zones: ZoneConfig
) -> Array:
    """What b pays for where it stands relative to a: contact + personal space + cone."""
    z = zone_params(zones)
    total: Array = _intrusion_u(
        gap, a_heading, a_vel[..., 0], a_vel[..., 1], disp_ab[..., 0], disp_ab[..., 1],
        *z[:9],
    )  # fmt: skip
    return total


def entering_share(b_vel: Array, disp_ba: Array, zones: ZoneConfig) -> Array:
    """Share of an intrusion into a's zones that b pays: entering is an act (DESIGN §2.3).

    ``closing`` is b's own speed toward a (``disp_ba`` points from b to a).  The share
    grows linearly with it and is 1 from ``full_charge_speed`` on; an agent standing still
    or moving away pays ``standing_share`` (default 0: "a person can avoid occurring
    social costs by avoiding to enter the specified zones").
    """
    z = zone_params(zones)
    share: Array = _entering_share_u(
        b_vel[..., 0], b_vel[..., 1], disp_ba[..., 0], disp_ba[..., 1],
        z.full_charge_speed, z.standing_share,
    )  # fmt: skip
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
    shape, (g, h, avx, avy, dx, dy, bvx, bvy) = flat_broadcast(
        gap, a_heading, a_vel[..., 0], a_vel[..., 1], disp_ab[..., 0], disp_ab[..., 1],
        b_vel[..., 0], b_vel[..., 1],
    )  # fmt: skip
    cost: Array = _charged_many(g, h, avx, avy, dx, dy, bvx, bvy, zone_array(zones)).reshape(shape)
    return cost

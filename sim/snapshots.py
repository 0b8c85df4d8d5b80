"""JSON-ready views of a world for drawing (docs/contracts.md)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from sim.crowd import DWELLING
from sim.market import MarketMap

if TYPE_CHECKING:
    from sim.world import World


def map_geometry(market: MarketMap) -> dict[str, Any]:
    return market.to_json()


def _r(value: float) -> float:
    return round(float(value), 4)


def zones_of(world: World, vx: float, vy: float) -> dict[str, Any]:
    z = world.config.zones
    speed = float(np.hypot(vx, vy))
    cone = (
        {"radius": _r(z.cone_time * speed), "half_angle": _r(z.cone_half_angle)}
        if speed > z.cone_min_speed
        else None
    )
    return {
        "personal": _r(z.personal_distance),
        "social": _r(z.social_distance),
        "rear_factor": z.rear_factor,
        "cone": cone,
    }


def pedestrian_views(world: World) -> list[dict[str, Any]]:
    """Every pedestrian as drawn; built from rounded arrays (this runs 20–30 times a second)."""
    z = world.config.zones
    peds = world.state[1:]
    speed = np.hypot(peds[:, 2], peds[:, 3])
    rows = np.round(peds, 4).tolist()
    headings = np.round(world.crowd.heading, 4).tolist()
    cone_radius = np.round(z.cone_time * speed, 4).tolist()
    moving = (speed > z.cone_min_speed).tolist()
    dwelling = (world.crowd.state == DWELLING).tolist()
    personal, social, half = _r(z.personal_distance), _r(z.social_distance), _r(z.cone_half_angle)
    radius = world.config.crowd.radius
    return [
        {
            "id": pid,
            "x": x,
            "y": y,
            "heading": h,
            "vx": vx,
            "vy": vy,
            "radius": radius,
            "dwelling": dw,
            "zones": {
                "personal": personal,
                "social": social,
                "rear_factor": z.rear_factor,
                "cone": {"radius": cr, "half_angle": half} if mv else None,
            },
        }
        for pid, (x, y, vx, vy), h, cr, mv, dw in zip(
            world.crowd.ids.tolist(), rows, headings, cone_radius, moving, dwelling, strict=True
        )
    ]


def snapshot(world: World) -> dict[str, Any]:
    cfg = world.config
    rx, ry, rvx, rvy = (float(v) for v in world.state[0])
    if world.robot_move == "C":
        rvx = rvy = 0.0
    pedestrians = pedestrian_views(world)
    conflict = world.conflict
    return {
        "t": _r(world.time),
        "step": world.steps,
        "done": world.done,
        "robot": {
            "id": -1,
            "x": _r(rx),
            "y": _r(ry),
            "heading": _r(world.robot_heading),
            "vx": _r(rvx),
            "vy": _r(rvy),
            "length": cfg.robot.length,
            "width": cfg.robot.width,
            "path": [[_r(x), _r(y)] for x, y in world.navigator.path],
            "zones": zones_of(world, rvx, rvy),
        },
        "pedestrians": pedestrians,
        "conflict": None
        if conflict is None
        else {
            "index": conflict.index,
            "game": conflict.games,
            "opponents": list(conflict.opponents),
            "principal": conflict.opponents[0] if conflict.opponents else None,
        },
        "pending": world.pending is not None,
        "mission": {
            "urgent": cfg.mission.urgent,
            "clock_s": _r(world.time),
            "delay_s": _r(world.time_delay()),
            "cost": _r(world.mission_cost()),
            "time_limit_s": cfg.time_limit_s,
        },
        "costs": {
            "social": _r(sum(c.max_social for c in world.conflicts)),
            "mission": _r(world.mission_cost()),
            "contacts": world.physics.robot_contacts,
        },
    }

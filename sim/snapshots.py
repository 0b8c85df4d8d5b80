"""JSON-ready views of a world for drawing (docs/contracts.md)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.config import ZoneConfig
from sim.crowd import DWELLING
from sim.episode import Episode, Statics, mission_cost_now, time_delay
from sim.market import MarketMap


def map_geometry(market: MarketMap) -> dict[str, Any]:
    return market.to_json()


def _r(value: float) -> float:
    return round(float(value), 4)


def zones_of(z: ZoneConfig, vx: float, vy: float) -> dict[str, Any]:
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


def pedestrian_views(episode: Episode, statics: Statics) -> list[dict[str, Any]]:
    """Every pedestrian as drawn; built from rounded arrays (this runs 20–30 times a second)."""
    z = statics.config.zones
    peds = episode.state[1:]
    speed = np.hypot(peds[:, 2], peds[:, 3])
    rows = np.round(peds, 4).tolist()
    headings = np.round(episode.crowd.heading, 4).tolist()
    cone_radius = np.round(z.cone_time * speed, 4).tolist()
    moving = (speed > z.cone_min_speed).tolist()
    dwelling = (episode.crowd.state == DWELLING).tolist()
    personal, social, half = _r(z.personal_distance), _r(z.social_distance), _r(z.cone_half_angle)
    radius = statics.config.crowd.radius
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
            episode.crowd.ids.tolist(), rows, headings, cone_radius, moving, dwelling, strict=True
        )
    ]


def snapshot(episode: Episode, statics: Statics) -> dict[str, Any]:
    """JSON-ready state for drawing; reads the episode, never changes it."""
    cfg = statics.config
    rx, ry, rvx, rvy = (float(v) for v in episode.state[0])
    if episode.robot_move == "C":
        rvx = rvy = 0.0
    pedestrians = pedestrian_views(episode, statics)
    conflict = episode.conflict
    delay = time_delay(episode, statics)
    mission = mission_cost_now(episode, statics)
    return {
        "t": _r(episode.time),
        "step": episode.steps,
        "done": episode.ended is not None,
        "robot": {
            "id": -1,
            "x": _r(rx),
            "y": _r(ry),
            "heading": _r(episode.robot_heading),
            "vx": _r(rvx),
            "vy": _r(rvy),
            "length": cfg.robot.length,
            "width": cfg.robot.width,
            "path": episode.navigator.rounded_path(),
            "zones": zones_of(cfg.zones.robot_zones(), rvx, rvy),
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
        "pending": episode.pending is not None,
        "mission": {
            "urgent": cfg.mission.urgent,
            "clock_s": _r(episode.time),
            "delay_s": _r(delay),
            "cost": _r(mission),
            "time_limit_s": cfg.time_limit_s,
        },
        "costs": {
            "social": _r(sum(c.max_social for c in episode.conflicts)),
            "mission": _r(mission),
            "contacts": episode.physics.robot_contacts,
        },
    }

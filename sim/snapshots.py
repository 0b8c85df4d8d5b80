"""JSON-ready views of a world for drawing (docs/contracts.md)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.config import ZoneConfig
from sim.crowd import DWELLING
from sim.episode import Episode, Statics, time_delay
from sim.market import MarketMap
from sim.mission import mission_cost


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
    mission = mission_cost(delay, cfg.mission)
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
        "conflict": _conflict_view(conflict),
        "pending": episode.pending is not None,
        "mission": {
            "urgent": cfg.mission.urgent,
            "clock_s": _r(episode.time),
            "delay_s": _r(delay),
            "cost": _r(mission),
            "time_limit_s": cfg.time_limit_s,
        },
        "costs": _costs_view(episode, mission),
    }


def frame_view(episode: Episode, statics: Statics) -> dict[str, Any]:
    """What a live frame needs, without building the snapshot's dict per agent.

    The agents are one array, robot first (``ids`` gives each row's id): columns x, y,
    heading, vx, vy, dwelling, each rounded exactly as ``snapshot()`` rounds it, so a frame
    made from this view equals one made from the snapshot. Everything else is the
    snapshot's own value. This runs for every frame of every live run.
    """
    rx, ry, rvx, rvy = (float(v) for v in episode.state[0])
    if episode.robot_move == "C":
        rvx = rvy = 0.0
    agents = np.empty((len(episode.state), 6))
    agents[0] = (_r(rx), _r(ry), _r(episode.robot_heading), _r(rvx), _r(rvy), 0.0)
    agents[1:, [0, 1, 3, 4]] = np.round(episode.state[1:], 4)
    agents[1:, 2] = np.round(episode.crowd.heading, 4)
    agents[1:, 5] = episode.crowd.state == DWELLING
    conflict = episode.conflict
    delay = time_delay(episode, statics)
    mission = mission_cost(delay, statics.config.mission)
    return {
        "t": _r(episode.time),
        "step": episode.steps,
        "done": episode.ended is not None,
        "ids": [-1, *episode.crowd.ids.tolist()],
        "agents": agents,
        "path": episode.navigator.rounded_path(),
        "conflict": _conflict_view(conflict),
        "pending": episode.pending is not None,
        "mission": {"delay_s": _r(delay), "cost": _r(mission)},
        "costs": _costs_view(episode, mission),
    }


def _conflict_view(conflict: Any) -> dict[str, Any] | None:
    if conflict is None:
        return None
    return {
        "index": conflict.index,
        "game": conflict.games,
        "opponents": list(conflict.opponents),
        "principal": conflict.opponents[0] if conflict.opponents else None,
    }


def _costs_view(episode: Episode, mission: float) -> dict[str, Any]:
    return {
        "social": _r(sum(c.max_social for c in episode.conflicts)),
        "mission": _r(mission),
        "contacts": episode.physics.robot_contacts,
    }

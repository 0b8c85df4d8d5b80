"""What a participant's page shows at a prompt, read off the snapshot it draws.

The page (``static/js/canvas.js``) draws the robot with its planned path, every
pedestrian with its movement cone, red lines to the opponents of the conflict, and a
HUD with the urgent banner, the mission clock against its limit and the delay.  It
never shows a payoff or any of the 13 features.  :func:`read_scene` turns a snapshot
(``sim.snapshots.snapshot``, the WebSocket's ``frame``) into the few cues a person can
read off that picture; the perceptual operators decide from these cues alone.  Numbers
are read at the precision the page has them: positions and velocities to the centimetre
(the server's frames, ``server/frames.py``), the delay to 0.1 s and the clock to the
second (the HUD), so a bot playing through the server reads the same scene as one
playing headless.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

__all__ = ["NEAR_M", "Scene", "read_scene"]

NEAR_M = 3.0  # m; a pedestrian this close to the robot counts as "near"
FAR_M = 50.0  # m; an opponent no longer drawn is treated as this far away
_PATH_STEP_M = 0.2  # m between the points of the robot's path tested against a cone


@dataclass(frozen=True)
class Scene:
    """The cues of one prompt, in the units a person would estimate them in."""

    distance_m: float  # gap between the robot's and the principal opponent's bodies
    closing_speed: float  # m/s at which that gap shrinks (negative: opening)
    cone_on_path: bool  # the principal opponent's movement cone covers the robot's path
    people_near: int  # pedestrians within NEAR_M of the robot
    opponents: int  # pedestrians marked as opponents (red lines)
    clock_fraction: float  # mission clock over its time limit
    urgent: bool  # the HUD's "URGENT mission" banner
    delay_s: float  # the HUD's "delay … s"

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def _cm(value: float) -> float:
    return round(float(value) * 100) / 100


def _as_drawn(agent: Mapping[str, Any]) -> dict[str, Any]:
    """An agent with its position and velocity at the frames' precision (cm, cm/s)."""
    return {**agent, **{k: _cm(agent[k]) for k in ("x", "y", "vx", "vy")}}


def _principal(snapshot: Mapping[str, Any], opponents: Sequence[int]) -> int | None:
    conflict = snapshot.get("conflict")
    if conflict and conflict.get("principal") is not None:
        return int(conflict["principal"])
    return int(opponents[0]) if opponents else None


def _in_cone(ped: Mapping[str, Any], x: float, y: float) -> bool:
    """Whether the point lies in the pedestrian's drawn movement cone (a sector)."""
    cone = ped["zones"].get("cone") if ped.get("zones") else None
    if not cone or not cone["radius"]:
        return False
    dx, dy = x - ped["x"], y - ped["y"]
    reach = math.hypot(dx, dy)
    if reach > cone["radius"]:
        return False
    if reach == 0.0:
        return True
    off_axis = math.atan2(dy, dx) - math.atan2(ped["vy"], ped["vx"])
    off_axis = (off_axis + math.pi) % (2 * math.pi) - math.pi
    return abs(off_axis) <= cone["half_angle"]


def _path_points(path: Sequence[Sequence[float]], reach: float) -> list[tuple[float, float]]:
    """Points every _PATH_STEP_M along the drawn path, up to ``reach`` metres of it."""
    points = [(float(path[0][0]), float(path[0][1]))] if path else []
    walked = 0.0
    for (ax, ay), (bx, by) in zip(path, path[1:], strict=False):
        length = math.hypot(bx - ax, by - ay)
        steps = max(1, math.ceil(length / _PATH_STEP_M))
        for k in range(1, steps + 1):
            points.append((ax + (bx - ax) * k / steps, ay + (by - ay) * k / steps))
        walked += length
        if walked >= reach:
            break
    return points


def _cone_on_path(robot: Mapping[str, Any], ped: Mapping[str, Any]) -> bool:
    cone = ped["zones"].get("cone") if ped.get("zones") else None
    if not cone:
        return False
    # Only the stretch of path the cone could reach: its radius beyond the robot's gap.
    gap = math.hypot(ped["x"] - robot["x"], ped["y"] - robot["y"])
    path = robot.get("path") or [[robot["x"], robot["y"]]]
    return any(_in_cone(ped, x, y) for x, y in _path_points(path, gap + cone["radius"]))


def read_scene(snapshot: Mapping[str, Any], opponents: Sequence[int]) -> Scene:
    """The cues of the prompt for ``opponents`` (principal first) in ``snapshot``.

    Reads only what the canvas draws: positions, velocities (the motion and the cones),
    the path, the conflict's opponents and the HUD's clock, limit, urgency and delay.
    The snapshot's ``costs`` and ``mission.cost`` are not drawn, so they are not read.
    """
    robot = _as_drawn(snapshot["robot"])
    robot["path"] = [[_cm(x), _cm(y)] for x, y in snapshot["robot"].get("path") or []]
    peds = {int(p["id"]): _as_drawn(p) for p in snapshot["pedestrians"]}
    mission = snapshot.get("mission") or {}
    near = sum(
        math.hypot(p["x"] - robot["x"], p["y"] - robot["y"]) <= NEAR_M for p in peds.values()
    )
    principal_id = _principal(snapshot, opponents)
    principal = peds.get(principal_id) if principal_id is not None else None
    distance, closing, on_path = FAR_M, 0.0, False
    if principal is not None:
        dx, dy = principal["x"] - robot["x"], principal["y"] - robot["y"]
        centres = math.hypot(dx, dy)
        bodies = float(principal["radius"]) + float(robot["width"]) / 2
        distance = max(centres - bodies, 0.0)
        if centres > 0.0:
            dvx, dvy = principal["vx"] - robot["vx"], principal["vy"] - robot["vy"]
            closing = -(dx * dvx + dy * dvy) / centres
        on_path = _cone_on_path(robot, principal)
    limit = float(mission.get("time_limit_s") or 0.0)
    clock = math.floor(float(mission.get("clock_s", snapshot.get("t", 0.0))))  # m:ss
    return Scene(
        distance_m=float(distance),
        closing_speed=float(closing),
        cone_on_path=bool(on_path),
        people_near=int(near),
        opponents=len(opponents),
        clock_fraction=clock / limit if limit > 0 else 0.0,
        urgent=bool(mission.get("urgent", False)),
        delay_s=round(float(mission.get("delay_s", 0.0)), 1),  # "delay 4.2 s"
    )

"""Lean frames: what the page needs to draw a run, the static part once, then only changes.

The ``map`` message carries, beside the map geometry, a ``draw`` block: the zone and
cone parameters, the robot's size, the pedestrians' radius, the mission's fixed facts and
the quantisation. Each ``frame`` then carries only what changed since the previous frame
of the same connection (docs/protocol.md, "Frames"):

- agents as integer rows ``[id, x, y, heading, vx, vy, dwelling]`` — positions in
  centimetres, velocities in cm/s, headings in milliradians — for the agents whose row
  changed, and ``gone``: the ids no longer in the world;
- the robot's planned ``path`` only when it was replanned; ``conflict``, ``pending``,
  ``done``, ``mission`` and ``costs`` only when they changed.

The first frame of a connection is complete. The browser (``static/js/canvas.js``,
``FrameDecoder``) rebuilds a snapshot-shaped object from these and derives each agent's
personal and social space and movement cone from its position, heading and velocity with
the ``draw.zones`` parameters, as ``sim`` does (a test checks the two agree). A person on a
phone gets well under 1 KB per frame instead of ~10 KB of JSON.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from sim import WorldConfig

Array = npt.NDArray[np.int64]

POSITION_SCALE = 100  # metres -> centimetres (and m/s -> cm/s)
ANGLE_SCALE = 1000  # radians -> milliradians
ROBOT_ID = -1


def draw_config(config: WorldConfig) -> dict[str, Any]:
    """The ``draw`` block of the ``map`` message: everything a frame leaves out."""
    zones = config.zones
    # The robot's own spaces may be smaller than a person's (ZoneConfig.robot_zones).
    robot_zones = zones.robot_zones() if hasattr(zones, "robot_zones") else zones
    return {
        "zones": _zone_parameters(zones),
        "robot_zones": _zone_parameters(robot_zones),
        "robot": {"id": ROBOT_ID, "length": config.robot.length, "width": config.robot.width},
        "pedestrian_radius": config.crowd.radius,
        "mission": {"urgent": config.mission.urgent, "time_limit_s": config.time_limit_s},
        "quantisation": {"position": POSITION_SCALE, "angle": ANGLE_SCALE},
    }


def _zone_parameters(zones: Any) -> dict[str, float]:
    return {
        "personal": zones.personal_distance,
        "social": zones.social_distance,
        "rear_factor": zones.rear_factor,
        "cone_time": zones.cone_time,
        "cone_half_angle": zones.cone_half_angle,
        "cone_min_speed": zones.cone_min_speed,
    }


def _position(value: float) -> int:
    return round(value * POSITION_SCALE)


# Each column of a frame view's agents (x, y, heading, vx, vy, dwelling) times its quantum.
ROW_SCALES = np.array(
    [POSITION_SCALE, POSITION_SCALE, ANGLE_SCALE, POSITION_SCALE, POSITION_SCALE, 1]
)


class FrameEncoder:
    """Encodes one connection's frame views as lean frames (keeps what it sent last)."""

    def __init__(self) -> None:
        self._ids: list[int] = []
        self._rows: Array = np.zeros((0, 6), dtype=np.int64)
        self._sent: dict[str, Any] = {}
        self._path: list[list[float]] | None = None  # the last path, before quantising

    def encode(self, view: dict[str, Any]) -> str:
        """The ``frame`` message for ``view`` (a ``World.frame_view()``), as JSON text."""
        message: dict[str, Any] = {
            "type": "frame",
            "t": round(view["t"] * 1000),
            "step": view["step"],
        }
        ids: list[int] = view["ids"]
        rows = np.rint(view["agents"] * ROW_SCALES).astype(np.int64)
        changed, gone = self._changes(ids, rows)
        self._ids, self._rows = ids, rows
        if changed:
            message["agents"] = changed
        if gone:
            message["gone"] = gone
        mission, costs = view["mission"], view["costs"]
        parts = {
            "conflict": view["conflict"],
            "pending": view["pending"],
            "done": view["done"],
            "mission": {"delay_s": round(mission["delay_s"], 1), "cost": round(mission["cost"], 2)},
            "costs": {key: round(value, 2) for key, value in costs.items()},
        }
        path = view["path"]
        if path != self._path:  # quantised only when the robot replanned
            self._path = path
            parts["path"] = [[_position(x), _position(y)] for x, y in path]
        for key, value in parts.items():
            if self._sent.get(key, ...) != value:
                message[key] = value
                self._sent[key] = value
        return json.dumps(message, separators=(",", ":"), allow_nan=False)

    def _changes(self, ids: list[int], rows: Array) -> tuple[list[list[int]], list[int]]:
        """The rows ``[id, x, y, heading, vx, vy, dwelling]`` that differ from the last
        frame's, and the ids no longer there. Usually the same agents in the same order:
        one array comparison; after a pedestrian was replaced, by id."""
        if ids == self._ids:
            moved = (rows != self._rows).any(axis=1)
            table = np.column_stack([np.asarray(ids, dtype=np.int64), rows])
            return table[moved].tolist(), []
        last = dict(zip(self._ids, self._rows.tolist(), strict=True))
        now = rows.tolist()
        changed = [[pid, *row] for pid, row in zip(ids, now, strict=True) if last.get(pid) != row]
        present = set(ids)
        return changed, [pid for pid in self._ids if pid not in present]


class FrameDecoder:
    """Rebuilds snapshots from a connection's lean frames: the Python twin of
    ``FrameDecoder`` in static/js/canvas.js (bots that watch the page, and tests).

    ``decode`` returns a dict shaped like ``world.snapshot()`` (docs/contracts.md) with
    quantised values and zones derived from the ``draw`` block, as the browser draws them.
    """

    def __init__(self, draw: dict[str, Any]) -> None:
        self.draw = draw
        self._rows: dict[int, list[int]] = {}
        self._parts: dict[str, Any] = {}

    def decode(self, frame: dict[str, Any]) -> dict[str, Any]:
        for pid in frame.get("gone", []):
            self._rows.pop(pid, None)
        for pid, *row in frame.get("agents", []):
            self._rows[pid] = row
        for key in ("path", "conflict", "pending", "done", "mission", "costs"):
            if key in frame:
                self._parts[key] = frame[key]
        t = frame["t"] / 1000
        parts = self._parts
        mission = self.draw["mission"]
        robot = {
            **self._agent(ROBOT_ID),
            "length": self.draw["robot"]["length"],
            "width": self.draw["robot"]["width"],
            "path": [[x / POSITION_SCALE, y / POSITION_SCALE] for x, y in parts.get("path", [])],
        }
        robot.pop("dwelling")
        radius = self.draw["pedestrian_radius"]
        pedestrians = [
            {**self._agent(pid), "radius": radius} for pid in self._rows if pid != ROBOT_ID
        ]
        return {
            "t": t,
            "step": frame["step"],
            "done": parts.get("done", False),
            "robot": robot,
            "pedestrians": pedestrians,
            "conflict": parts.get("conflict"),
            "pending": parts.get("pending", False),
            "mission": {**mission, "clock_s": t, **parts.get("mission", {})},
            "costs": parts.get("costs", {}),
        }

    def _zones(self, pid: int) -> dict[str, Any]:
        if pid == ROBOT_ID:
            return dict(self.draw.get("robot_zones", self.draw["zones"]))
        return dict(self.draw["zones"])

    def _agent(self, pid: int) -> dict[str, Any]:
        x, y, heading, vx, vy, dwelling = self._rows[pid]
        vx_m, vy_m = vx / POSITION_SCALE, vy / POSITION_SCALE
        return {
            "id": pid,
            "x": x / POSITION_SCALE,
            "y": y / POSITION_SCALE,
            "heading": heading / ANGLE_SCALE,
            "vx": vx_m,
            "vy": vy_m,
            "dwelling": bool(dwelling),
            "zones": derived_zones(self._zones(pid), vx_m, vy_m),
        }


def derived_zones(zones: dict[str, Any], vx: float, vy: float) -> dict[str, Any]:
    """An agent's zones as the page derives them: the sim's rule (sim/snapshots.py)."""
    speed = math.hypot(vx, vy)
    cone = None
    if speed > zones["cone_min_speed"]:
        cone = {"radius": zones["cone_time"] * speed, "half_angle": zones["cone_half_angle"]}
    return {
        "personal": zones["personal"],
        "social": zones["social"],
        "rear_factor": zones["rear_factor"],
        "cone": cone,
    }

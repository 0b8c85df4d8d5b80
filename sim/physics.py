"""The pymunk space of a world: static market, dynamic agents, counted contacts."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pymunk
import pymunk.batch
from numpy.typing import NDArray

from sim.market import MarketMap

ROBOT_TYPE, PEDESTRIAN_TYPE, STATIC_TYPE = 1, 2, 3
PEDESTRIAN_MASS = 70.0  # kg
ROBOT_MASS = 110.0  # kg (BigDog)
WALL_RADIUS = 0.05  # m


@dataclass
class Physics:
    """A pymunk space with one robot body (index 0) and a fixed pool of pedestrian bodies.

    Bodies are never removed, so the batch API returns them in insertion order: row 0 is
    the robot, rows 1..N the pedestrians.
    """

    space: pymunk.Space
    robot: pymunk.Body
    pedestrians: list[pymunk.Body]
    robot_contacts: int = 0
    pedestrian_contacts: int = 0
    _buffer: pymunk.batch.Buffer = field(default_factory=pymunk.batch.Buffer)

    def states(self) -> NDArray[np.float64]:
        """(1 + N, 4) array of x, y, vx, vy for the robot then every pedestrian."""
        self._buffer.clear()
        fields = pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY
        pymunk.batch.get_space_bodies(self.space, fields, self._buffer)
        data = np.frombuffer(self._buffer.float_buf(), dtype=np.float64)
        # The space's static body is iterated last; drop its row.
        return data.reshape(-1, 4)[: 1 + len(self.pedestrians)].copy()

    def set_velocities(self, velocities: NDArray[np.float64]) -> None:
        """Set every body's velocity from a (1 + N, 2) array (robot first)."""
        buf = pymunk.batch.Buffer()
        # One extra (zero) row for the static body, which the batch setter visits too.
        flat = np.zeros(2 * (len(velocities) + 1))
        flat[: 2 * len(velocities)] = np.asarray(velocities, dtype=np.float64).ravel()
        buf.set_float_buf(flat)
        pymunk.batch.set_space_bodies(self.space, pymunk.batch.BodyFields.VELOCITY, buf)

    def step(self, dt: float) -> None:
        self.space.step(dt)


def build_physics(
    market: MarketMap,
    robot_pos: tuple[float, float],
    robot_heading: float,
    robot_size: tuple[float, float],
    ped_pos: NDArray[np.float64],
    ped_radius: float,
) -> Physics:
    space = pymunk.Space()
    space.iterations = 6
    static = space.static_body
    shapes: list[pymunk.Shape] = []
    for (x1, y1), (x2, y2) in market.walls:
        shapes.append(pymunk.Segment(static, (x1, y1), (x2, y2), WALL_RADIUS))
    for stall in market.stalls:
        shapes.append(pymunk.Poly(static, list(stall)))
    for shape in shapes:
        shape.collision_type = STATIC_TYPE
        shape.friction = 0.0
    space.add(*shapes)

    robot = pymunk.Body(ROBOT_MASS, math.inf)
    robot.position = robot_pos
    robot.angle = robot_heading
    box = pymunk.Poly.create_box(robot, robot_size)
    box.collision_type = ROBOT_TYPE
    box.friction = 0.0
    space.add(robot, box)

    bodies = []
    for x, y in ped_pos:
        body = pymunk.Body(PEDESTRIAN_MASS, math.inf)
        body.position = (float(x), float(y))
        circle = pymunk.Circle(body, ped_radius)
        circle.collision_type = PEDESTRIAN_TYPE
        circle.friction = 0.0
        space.add(body, circle)
        bodies.append(body)

    physics = Physics(space=space, robot=robot, pedestrians=bodies)

    def robot_touch(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        physics.robot_contacts += 1

    def pedestrian_touch(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        physics.pedestrian_contacts += 1

    space.on_collision(ROBOT_TYPE, PEDESTRIAN_TYPE, begin=robot_touch)
    space.on_collision(PEDESTRIAN_TYPE, PEDESTRIAN_TYPE, begin=pedestrian_touch)
    return physics

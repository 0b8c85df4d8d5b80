"""How far robot contacts shove pedestrians, measured in the real pymunk world (issue 11, rule 3).

The world sets every body's velocity before each pymunk step, and pymunk (Chipmunk 7)
integrates positions first, then finds contacts and applies their impulses to the
velocities.  So a shove shows twice:

- at once, as a small position correction while bodies overlap: the step moves a
  pedestrian further than its commanded velocity × dt;
- mostly later, as velocity: the impulse is left in the pedestrian's velocity, which its
  steering relaxes toward its target over ``relaxation_time`` (0.4 s), so the next
  commanded velocities still carry part of it.

A measure of "position after − position before − commanded velocity × dt" alone sees
only the first (it reads 0 on a shove of 30 cm).  This meter counts both: it reads each
robot–pedestrian impulse off the robot's arbiters, keeps the part of each pedestrian's
velocity that robot impulses put there, and, by calling the world's own velocity rule a
second time without that part, finds how much of each commanded velocity is the robot's
doing.  Per pedestrian and contact episode (from its first touch until it no longer
touches the robot and the carried velocity has died down below ``SETTLED`` m/s) the
displacement due to the robot is summed as a vector; the shove of the episode is the
largest length that sum reaches.  The measurement only reads: the run is the same, bit
for bit, with the meter on (the velocity rule is called on copies, the step unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import sim.dynamics
from sim import World
from sim.physics import PEDESTRIAN_MASS

Array = NDArray[np.float64]
SETTLED = 0.01  # m/s: a contact episode ends once the robot's share of the velocity is below


@dataclass
class Episode:
    """One pedestrian's contact episode with the robot."""

    pedestrian: int  # index in the crowd
    started: float  # s
    shove: float = 0.0  # m: the largest net displacement due to the robot in the episode
    position_only: float = 0.0  # m: the same from the position corrections alone
    steps_touching: int = 0


@dataclass
class ShoveMeter:
    """Attach to a world after ``reset`` with ``ShoveMeter.attach(world, monkeypatch)``."""

    world: World
    n: int
    carried: Array  # (N, 2) m/s of each pedestrian's velocity that robot impulses put there
    robot_part: Array  # (N, 2) m/s of this step's commanded velocity that is the robot's doing
    net: Array  # (N, 2) m: displacement due to the robot in the open episode
    net_position: Array  # (N, 2) m: the position corrections alone
    touched_before: NDArray[np.bool_]
    open: dict[int, Episode] = field(default_factory=dict)
    episodes: list[Episode] = field(default_factory=list)
    _pending_cf: Array | None = None

    @classmethod
    def attach(cls, world: World, monkeypatch: pytest.MonkeyPatch) -> ShoveMeter:
        n = len(world.episode.physics.pedestrians)
        zeros = np.zeros((n, 2))
        meter = cls(
            world, n, zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy(), np.zeros(n, bool)
        )
        physics = world.episode.physics
        index = {id(body): k for k, body in enumerate(physics.pedestrians)}
        real_step = physics.step
        real_relaxed = sim.dynamics.relaxed_velocities
        real_keep_clear = getattr(sim.dynamics, "keep_clear_of_robot", None)

        def relaxed(vel: Array, target: Array, walking: Any, dt: float, config: Any) -> Array:
            out: Array = real_relaxed(vel, target, walking, dt, config)
            if vel.shape == (n, 2):
                without = real_relaxed(vel - meter.carried, target, walking, dt, config)
                meter.robot_part = out - without
                meter._pending_cf = without
            return out

        def keep_clear(relaxed_vel: Array, *rest: Any) -> Array:
            assert real_keep_clear is not None
            out: Array = real_keep_clear(relaxed_vel, *rest)
            if meter._pending_cf is not None and relaxed_vel.shape == (n, 2):
                meter.robot_part = out - real_keep_clear(meter._pending_cf, *rest)
            meter._pending_cf = None
            return out

        def step(dt: float) -> None:
            before = physics.states()
            real_step(dt)
            after = physics.states()
            impulse = np.zeros((n, 2))
            touching = np.zeros(n, bool)

            def collect(arbiter: Any) -> None:
                first, second = arbiter.shapes
                # total_impulse is the impulse on the first shape's body.
                if first.body is physics.robot:
                    k, sign = index.get(id(second.body)), -1.0
                else:
                    k, sign = index.get(id(first.body)), 1.0
                if k is not None:
                    j = arbiter.total_impulse
                    impulse[k] += (sign * j.x, sign * j.y)
                    touching[k] = True

            physics.robot.each_arbiter(collect)
            meter.record(before, after, impulse, touching, dt)

        monkeypatch.setattr(sim.dynamics, "relaxed_velocities", relaxed)
        if real_keep_clear is not None:
            monkeypatch.setattr(sim.dynamics, "keep_clear_of_robot", keep_clear)
        monkeypatch.setattr(physics, "step", step)
        return meter

    def record(
        self, before: Array, after: Array, impulse: Array, touching: NDArray[np.bool_], dt: float
    ) -> None:
        correction = after[1:, :2] - before[1:, :2] - before[1:, 2:] * dt
        correction = np.where((touching | self.touched_before)[:, None], correction, 0.0)
        moved = self.robot_part * dt + correction
        self.carried = self.robot_part + impulse / PEDESTRIAN_MASS
        self.robot_part = np.zeros((self.n, 2))
        self.touched_before = touching
        now = self.world.episode.time
        for new in np.nonzero(touching)[0]:
            if int(new) not in self.open:
                self.open[int(new)] = Episode(int(new), now)
                self.net[new] = self.net_position[new] = 0.0
        for k, episode in list(self.open.items()):
            self.net[k] += moved[k]
            self.net_position[k] += correction[k]
            episode.shove = max(episode.shove, float(np.hypot(*self.net[k])))
            episode.position_only = max(
                episode.position_only, float(np.hypot(*self.net_position[k]))
            )
            episode.steps_touching += int(touching[k])
            if not touching[k] and float(np.hypot(*self.carried[k])) < SETTLED:
                self.episodes.append(self.open.pop(k))

    def close(self) -> list[Episode]:
        """All contact episodes, the open ones included."""
        self.episodes.extend(self.open.values())
        self.open.clear()
        return self.episodes

    @property
    def largest(self) -> float:
        return max((e.shove for e in [*self.episodes, *self.open.values()]), default=0.0)

"""One physics step of a world: crowd life, steering (vectorised), the robot's motion."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sim.crowd import ARRIVAL_DISTANCE, DWELLING, LEAVING, WALKING, avoidance, respawn

if TYPE_CHECKING:
    from sim.world import World

Array = NDArray[np.float64]
ROBOT_CLEARANCE = 2.0  # m: nobody starts closer than this to the robot
AVOIDANCE_EVERY = 2  # steps between social-force updates (15 Hz is plenty for walking)
PLANNING_RADIUS = 6.0  # m: pedestrians farther away do not change the robot's plan


def initial_positions(world: World) -> Array:
    """Pedestrians start on free aisle cells, apart from each other and the robot."""
    grid = world.grids.pedestrian
    free_i, free_j = np.nonzero(~np.asarray(grid.blocked))
    centres = np.stack([(free_i + 0.5) * grid.resolution, (free_j + 0.5) * grid.resolution], 1)
    start = np.asarray(world.market.robot_start)
    ok = np.hypot(*(centres - start).T) > ROBOT_CLEARANCE
    centres = centres[ok]
    chosen: list[Array] = []
    min_gap = 2 * world.config.crowd.radius + 0.15
    for k in world.rng.permutation(len(centres)):
        if len(chosen) == world.config.crowd.size:
            break
        p = centres[k]
        if all(math.hypot(*(p - q)) > min_gap for q in chosen):
            chosen.append(p)
    return np.array(chosen).reshape(-1, 2)


def step(world: World) -> None:
    """Advance physics by dt with the current moves and steering."""
    cfg = world.config
    cells = world.grids.pedestrian_cells(world.ped_pos)
    update_crowd_life(world, cells)
    ped_vel = crowd_velocities(world, cells)
    robot_vel = robot_velocity(world)
    world.physics.set_velocities(np.vstack([robot_vel[None, :], ped_vel]))
    speed = math.hypot(robot_vel[0], robot_vel[1])
    if speed > 1e-3:
        world.robot_heading = math.atan2(robot_vel[1], robot_vel[0])
        world.physics.robot.angle = world.robot_heading
    world.physics.step(cfg.dt)
    world.steps += 1
    world.time = world.steps * cfg.dt
    world.state = world.physics.states()
    moving = np.hypot(world.ped_vel[:, 0], world.ped_vel[:, 1]) > 0.05
    world.crowd.heading = np.where(
        moving, np.arctan2(world.ped_vel[:, 1], world.ped_vel[:, 0]), world.crowd.heading
    )
    if world.steps % world_interval(cfg.robot.replan_interval, cfg.dt) == 0:
        near = np.hypot(*(world.ped_pos - world.robot_pos).T) < PLANNING_RADIUS
        world.navigator.replan(world.robot_pos, world.ped_pos[near])


def world_interval(seconds: float, dt: float) -> int:
    return max(1, int(round(seconds / dt)))


def update_crowd_life(world: World, cells: tuple[NDArray[np.int64], NDArray[np.int64]]) -> None:
    """Arrivals, dwelling, choosing the next shop, leaving and being replaced."""
    crowd, grids, cfg = world.crowd, world.grids, world.config.crowd
    i, j = cells
    dist = grids.target_distance[crowd.target, i, j]
    arrived = (dist <= ARRIVAL_DISTANCE) & (crowd.state != DWELLING)
    for k in np.nonzero(arrived & (crowd.state == WALKING))[0]:
        crowd.state[k] = DWELLING
        crowd.dwell_until[k] = world.time + world.rng.uniform(cfg.dwell_min, cfg.dwell_max)
    for k in np.nonzero(arrived & (crowd.state == LEAVING))[0]:
        respawn(crowd, int(k), world.rng, cfg, grids.n_shops)
        gate = world.rng.integers(0, len(world.market.gates))
        world.physics.pedestrians[k].position = entry_point(world, int(gate))
        world.state[1 + k, :2] = world.physics.pedestrians[k].position
    done = (crowd.state == DWELLING) & (world.time >= crowd.dwell_until)
    for k in np.nonzero(done)[0]:
        crowd.visits_left[k] -= 1
        if crowd.visits_left[k] > 0:
            crowd.state[k] = WALKING
            crowd.target[k] = world.rng.integers(0, grids.n_shops)
        else:
            crowd.state[k] = LEAVING
            crowd.target[k] = grids.n_shops + world.rng.integers(0, len(world.market.gates))


def entry_point(world: World, gate: int) -> tuple[float, float]:
    """A free cell just inside gate ``gate``."""
    grid = world.grids.pedestrian
    gx, gy = world.market.gates[gate]
    inward = np.array([world.market.width / 2 - gx, world.market.height / 2 - gy])
    inward /= max(float(np.hypot(*inward)), 1e-9)
    x, y = gx + 1.0 * inward[0], gy + 1.0 * inward[1]
    i, j = grid.nearest_free(*grid.cell_of(x, y))
    return grid.centre(i, j)


def crowd_velocities(world: World, cells: tuple[NDArray[np.int64], NDArray[np.int64]]) -> Array:
    """Desired velocity along the shop's flow field + avoidance + noise, relaxed in time."""
    crowd, grids, cfg = world.crowd, world.grids, world.config.crowd
    if crowd.size == 0:
        return np.zeros((0, 2))
    pos, vel = world.ped_pos, world.ped_vel
    i, j = cells
    direction = grids.target_flow[crowd.target, i, j].astype(np.float64)
    walking = crowd.state != DWELLING
    desired = direction * (crowd.pref_speed * walking)[:, None]
    if world.steps % AVOIDANCE_EVERY == 0 or world.crowd_push.shape != pos.shape:
        world.crowd_push = avoidance(pos, vel, cfg.radius, cfg) + robot_push(world)
    push = world.crowd_push
    noise = world.rng.normal(0.0, cfg.noise, (crowd.size, 2)) * walking[:, None]
    crowd.intent = desired
    target = desired + push * cfg.relaxation_time + noise
    new_vel = vel + (target - vel) * min(1.0, world.config.dt / cfg.relaxation_time)
    speed = np.hypot(new_vel[:, 0], new_vel[:, 1])
    new_vel *= np.minimum(1.0, cfg.speed_max / np.maximum(speed, 1e-9))[:, None]
    yielding = crowd.yield_until > world.time
    new_vel[yielding | (~walking & (speed < 0.2))] = 0.0
    new_vel[yielding] = crowd.aside[yielding]
    result: Array = new_vel
    return result


def robot_push(world: World) -> Array:
    """Pedestrians keep a little distance from the robot's body."""
    cfg = world.config.crowd
    disp = world.ped_pos - world.robot_pos
    dist = np.hypot(disp[:, 0], disp[:, 1])
    gap = dist - cfg.radius - world.config.robot.length / 2
    weight = np.where(gap < cfg.avoidance_range, np.exp(-np.maximum(gap, 0.0) / 0.35), 0.0)
    push: Array = (
        cfg.robot_avoidance_strength * weight[:, None] * disp / np.maximum(dist, 1e-6)[:, None]
    )
    return push


def robot_velocity(world: World) -> Array:
    """Stand still while playing C; otherwise follow the D* Lite plan at cruise speed."""
    if world.robot_move == "C":
        return np.zeros(2)
    carrot = world.navigator.carrot(world.robot_pos)
    to = carrot - world.robot_pos
    dist = float(np.hypot(*to))
    if dist < 1e-6:
        return np.zeros(2)
    velocity: Array = to / dist * world.config.robot.cruise_speed
    return velocity

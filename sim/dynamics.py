"""One physics step of a crossing: crowd life, steering (vectorised), the robot's motion."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sim.crowd import ARRIVAL_DISTANCE, DWELLING, LEAVING, WALKING, respawn
from sim.episode import Episode, Statics
from sim.keep_clear import keep_clear_of_robot
from sim.steering import (
    anticipation_horizons,
    crowd_targets,
    desired_velocities,
    pedestrian_push,
    relaxed_velocities,
    robot_push,
    safety_factor,
)

Array = NDArray[np.float64]
ROBOT_CLEARANCE = 2.0  # m: nobody starts closer than this to the robot
AVOIDANCE_EVERY = 3  # steps between avoidance-force updates (10 Hz, the look-ahead's sample rate)
PLANNING_RADIUS = 6.0  # m: pedestrians farther away do not change the robot's plan


def steps_per(seconds: float, dt: float) -> int:
    """Number of physics steps in an interval of ``seconds`` (at least 1)."""
    return max(1, int(round(seconds / dt)))


def initial_positions(statics: Statics, rng: np.random.Generator) -> Array:
    """Pedestrians start on free aisle cells, apart from each other and the robot."""
    grid = statics.grids.pedestrian
    free_i, free_j = np.nonzero(~np.asarray(grid.blocked))
    centres = np.stack([(free_i + 0.5) * grid.resolution, (free_j + 0.5) * grid.resolution], 1)
    start = np.asarray(statics.market.robot_start)
    clear = np.hypot(*(centres - start).T) > ROBOT_CLEARANCE
    centres = centres[clear]
    chosen: list[Array] = []
    min_gap = 2 * statics.config.crowd.radius + 0.15
    for k in rng.permutation(len(centres)):
        if len(chosen) == statics.config.crowd.size:
            break
        p = centres[k]
        if all(math.hypot(*(p - q)) > min_gap for q in chosen):
            chosen.append(p)
    return np.array(chosen).reshape(-1, 2)


def step(episode: Episode, statics: Statics) -> None:
    """Advance physics by dt with the current moves and steering."""
    cfg = statics.config
    update_crowd_life(episode, statics)
    robot_vel = robot_velocity(episode, statics) if episode.started else np.zeros(2)
    ped_vel = crowd_velocities(episode, statics, robot_vel)
    episode.physics.set_velocities(np.vstack([robot_vel[None, :], ped_vel]))
    speed = math.hypot(robot_vel[0], robot_vel[1])
    if speed > 1e-3:
        episode.robot_heading = math.atan2(robot_vel[1], robot_vel[0])
        episode.physics.robot.angle = episode.robot_heading
    before = episode.robot_pos.copy()
    episode.physics.step(cfg.dt)
    episode.steps += 1
    episode.time = episode.steps * cfg.dt
    episode.state = episode.physics.states()
    episode.odometer += float(np.hypot(*(episode.robot_pos - before)))
    if not episode.started:
        # The robot is held at its start until the warm-up ends.
        episode.physics.robot.position = statics.market.robot_start
        episode.physics.robot.velocity = (0.0, 0.0)
        episode.state[0] = (*statics.market.robot_start, 0.0, 0.0)
    moving = np.hypot(episode.ped_vel[:, 0], episode.ped_vel[:, 1]) > 0.05
    episode.crowd.heading = np.where(
        moving, np.arctan2(episode.ped_vel[:, 1], episode.ped_vel[:, 0]), episode.crowd.heading
    )
    if episode.started and episode.steps % steps_per(cfg.robot.replan_interval, cfg.dt) == 0:
        replan(episode)


def replan(episode: Episode) -> None:
    """Repair the robot's plan: walking pedestrians nearby cost extra, dwellers are obstacles."""
    near = np.hypot(*(episode.ped_pos - episode.robot_pos).T) < PLANNING_RADIUS
    dwelling = episode.crowd.state == DWELLING
    episode.navigator.replan(
        episode.robot_pos, episode.ped_pos[near & ~dwelling], episode.ped_pos[near & dwelling]
    )


def update_crowd_life(episode: Episode, statics: Statics) -> None:
    """Arrivals, dwelling, choosing the next shop, leaving and being replaced."""
    crowd, grids, cfg = episode.crowd, statics.grids, statics.config.crowd
    rng, now = episode.rng, episode.time
    i, j = grids.pedestrian_cells(episode.ped_pos)
    dist = grids.target_distance[crowd.target, i, j]
    arrived = (dist <= ARRIVAL_DISTANCE) & (crowd.state != DWELLING)
    for k in np.nonzero(arrived & (crowd.state == WALKING))[0]:
        crowd.state[k] = DWELLING
        crowd.dwell_until[k] = now + rng.uniform(cfg.dwell_min, cfg.dwell_max)
    for k in np.nonzero(arrived & (crowd.state == LEAVING))[0]:
        respawn(crowd, int(k), rng, cfg, grids.n_shops)
        gate = rng.integers(0, len(statics.market.gates))
        episode.physics.pedestrians[k].position = entry_point(statics, int(gate))
        episode.state[1 + k, :2] = episode.physics.pedestrians[k].position
    done = (crowd.state == DWELLING) & (now >= crowd.dwell_until)
    for k in np.nonzero(done)[0]:
        crowd.visits_left[k] -= 1
        if crowd.visits_left[k] > 0:
            crowd.state[k] = WALKING
            crowd.target[k] = rng.integers(0, grids.n_shops)
        else:
            crowd.state[k] = LEAVING
            crowd.target[k] = grids.n_shops + rng.integers(0, len(statics.market.gates))


def entry_point(statics: Statics, gate: int) -> tuple[float, float]:
    """A free cell just inside gate ``gate``."""
    grid, market = statics.grids.pedestrian, statics.market
    gx, gy = market.gates[gate]
    inward = np.array([market.width / 2 - gx, market.height / 2 - gy])
    inward /= max(float(np.hypot(*inward)), 1e-9)
    x, y = gx + 1.0 * inward[0], gy + 1.0 * inward[1]
    i, j = grid.nearest_free(*grid.cell_of(x, y))
    return grid.centre(i, j)


def crowd_velocities(episode: Episode, statics: Statics, robot_vel: Array) -> Array:
    """Route + avoidance (of each other and of the robot) + noise, relaxed in time.

    The same functions the look-ahead integrates (``sim.steering``); only the noise is
    the world's own.
    """
    crowd, grids, world_cfg = episode.crowd, statics.grids, statics.config
    cfg = world_cfg.crowd
    if crowd.size == 0:
        return np.zeros((0, 2))
    pos, vel = episode.ped_pos, episode.ped_vel
    walking = crowd.state != DWELLING
    desired = desired_velocities(
        grids.target_flow, grids.pedestrian.resolution, crowd.target, pos, crowd.pref_speed, walking
    )
    if episode.steps % AVOIDANCE_EVERY == 0 or episode.crowd_push.shape != pos.shape:
        horizon = anticipation_horizons(crowd.defy_until > episode.time + 1e-9, cfg)
        episode.crowd_push = pedestrian_push(pos, desired, vel, cfg.radius, cfg) + robot_push(
            pos,
            desired,
            episode.robot_pos,
            robot_vel,
            world_cfg.robot.length / 2,
            cfg.radius,
            horizon,
            cfg,
        )
    noise = episode.rng.normal(0.0, cfg.noise, (crowd.size, 2)) * walking[:, None]
    crowd.intent = desired
    yielding = crowd.yield_until > episode.time + 1e-9
    factor = np.where(yielding, crowd.yield_factor, 1.0)
    aside = np.where(yielding[:, None], crowd.aside, 0.0)
    target = crowd_targets(desired, factor, aside, episode.crowd_push, cfg) + noise
    relaxed = relaxed_velocities(vel, target, walking, world_cfg.dt, cfg)
    robot = world_cfg.robot
    return keep_clear_of_robot(
        relaxed,
        pos,
        episode.robot_pos,
        robot_vel,
        episode.robot_heading,
        robot.length / 2,
        robot.width / 2,
        cfg.radius,
        world_cfg.dt,
    )


def robot_velocity(episode: Episode, statics: Statics) -> Array:
    """Stand still while playing C; otherwise follow the plan, slowed by the safety layer."""
    if episode.robot_move == "C":
        return np.zeros(2)
    cfg = statics.config
    carrot = episode.navigator.carrot(episode.robot_pos)
    to = carrot - episode.robot_pos
    dist = float(np.hypot(*to))
    if dist < 1e-6:
        return np.zeros(2)
    direction = to / dist
    factor = float(
        safety_factor(episode.robot_pos, direction, episode.ped_pos, cfg.crowd.radius, cfg.robot)
    )
    velocity: Array = direction * cfg.robot.cruise_speed * factor
    return velocity

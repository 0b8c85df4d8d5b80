"""The robot's micro-conflict life cycle inside a world: detect, play games, resolve."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sim.conflicts import Game, MicroConflict, features, game_tables
from sim.crowd import DWELLING
from sim.crowd_games import conflicting_pairs, pedestrian_moves
from sim.dynamics import world_interval
from sim.features import DecisionRequest, Move
from sim.lookahead import Scene, headings, pair_dd_social, price_rollouts
from sim.strategies import STRATEGIES, choose_move, fictitious_belief
from sim.zones import box_circle_distance, intrusion_cost

if TYPE_CHECKING:
    from sim.world import World

Array = NDArray[np.float64]
SCENE_RADIUS = 8.0  # m: pedestrians farther from the robot do not enter a look-ahead
AHEAD_HALF_ANGLE_DEG = 100.0  # opponents are within this angle of the robot's heading
PEDESTRIAN_MISSION_WEIGHT = 1.0
STEP_ASIDE_SPEED = 0.5  # m/s of a pedestrian giving way to the robot


def check_games(world: World) -> DecisionRequest | None:
    """Called before every physics step: finish games, start games, play the crowd's games."""
    cfg = world.config
    detect_every = world_interval(cfg.game.detection_interval, cfg.dt)
    if world.game is not None:
        if world.steps % detect_every == 0:
            track_social_cost(world)
        if world.time + 1e-9 < world.game_ends_at:
            return None
        world.game, world.robot_move = None, None
        return next_game(world)
    if world.steps % world_interval(cfg.game.crowd_game_interval, cfg.dt) == 0:
        play_crowd_games(world)
    if world.steps % detect_every != 0:
        return None
    opponents = conflict_candidates(world, exclude=())
    if not opponents:
        return None
    start_conflict(world, opponents)
    return start_game(world)


def scene_of(world: World) -> tuple[Scene, NDArray[np.int64]]:
    """The look-ahead's view of the world: the robot and the pedestrians near it."""
    near = np.nonzero(np.hypot(*(world.ped_pos - world.robot_pos).T) < SCENE_RADIUS)[0]
    cfg = world.config
    scene = Scene(
        robot_pos=world.robot_pos.copy(),
        robot_heading=world.robot_heading,
        robot_path=world.navigator.path.copy(),
        robot_speed=cfg.robot.cruise_speed,
        robot_half_length=cfg.robot.length / 2,
        robot_half_width=cfg.robot.width / 2,
        ped_pos=world.ped_pos[near].copy(),
        ped_vel=world.ped_vel[near].copy(),
        ped_intent=world.crowd.intent[near].copy(),
        ped_heading=world.crowd.heading[near].copy(),
        ped_radius=cfg.crowd.radius,
    )
    return scene, near


def conflict_candidates(world: World, exclude: tuple[int, ...]) -> list[int]:
    """Ids of pedestrians whose pair (D, D) game with the robot has a social cost, largest first."""
    scene, near = scene_of(world)
    cfg = world.config
    disp = scene.ped_pos - scene.robot_pos
    dist = np.hypot(disp[:, 0], disp[:, 1])
    along = disp[:, 0] * np.cos(scene.robot_heading) + disp[:, 1] * np.sin(scene.robot_heading)
    # Only those ahead of the robot: stopping cannot give way to someone behind it.
    ahead = along >= np.cos(np.radians(AHEAD_HALF_ANGLE_DEG)) * dist
    local = np.nonzero((dist < cfg.game.detection_radius) & ahead)[0]
    values = pair_dd_social(scene, local, cfg.zones, cfg.game.tau, cfg.game.samples)
    order = np.argsort(-values, kind="stable")
    ids = [int(world.crowd.ids[near[local[k]]]) for k in order if values[k] > 0]
    return [i for i in ids if i not in exclude][: cfg.game.max_opponents]


def start_conflict(world: World, opponents: list[int]) -> None:
    cfg = world.config
    nd = int((np.hypot(*(world.ped_pos - world.robot_pos).T) <= cfg.game.nd_radius).sum())
    conflict = MicroConflict(
        index=len(world.conflicts),
        opponents=opponents,
        started_at=world.time,
        nd=nd,
        delta_mission=world.mission_cost(),
        td=world.time_delay(),
        delta_smax=world.largest_social,
    )
    world.conflicts.append(conflict)
    world.conflict = conflict
    track_social_cost(world)


def next_game(world: World) -> DecisionRequest | None:
    """After a game: resolve the conflict once its pedestrian's (D, D) costs nothing again.

    A micro-conflict is the robot's with one pedestrian, its principal; others in conflict
    with the robot at the same time join its games as further opponents (n players) and
    leave them as they come and go.  When the principal's pair (D, D) game has no social
    cost left the conflict is resolved; anyone still in conflict starts a new one.
    """
    conflict = world.conflict
    assert conflict is not None
    principal = conflict.opponents[0]
    candidates = conflict_candidates(world, exclude=())
    if principal not in candidates or conflict.games >= world.config.game.max_games:
        close_conflict(world)
        return None
    others = [pid for pid in candidates if pid != principal]
    conflict.opponents = [principal, *others][: world.config.game.max_opponents]
    return start_game(world)


def close_conflict(world: World) -> None:
    conflict = world.conflict
    if conflict is None:
        return
    world.largest_social = max(world.largest_social, conflict.max_social)
    world.conflict, world.game, world.robot_move = None, None, None


def start_game(world: World) -> DecisionRequest:
    """Price the game by look-ahead, draw the opponents' moves, ask for the robot's."""
    cfg = world.config
    conflict = world.conflict
    assert conflict is not None
    scene, near = scene_of(world)
    index_of = {int(world.crowd.ids[k]): n for n, k in enumerate(near)}
    conflict.opponents = [i for i in conflict.opponents if i in index_of]
    local = [index_of[i] for i in conflict.opponents]
    costs = price_rollouts(scene, local, cfg.zones, cfg.game.tau, cfg.game.samples)
    td = world.time_delay()
    robot, own, by_combo = game_tables(costs, td, cfg.mission, PEDESTRIAN_MISSION_WEIGHT)
    all_d = costs.combos.index("D|" + "D" * len(local))
    if conflict.delta_social is None:
        conflict.delta_social = float(costs.robot_social[all_d])
    moves = tuple(
        draw_opponent_move(world, conflict, pid, int(near[n]), robot, own[k])
        for k, (pid, n) in enumerate(zip(conflict.opponents, local, strict=True))
    )
    world.game = Game(robot, own[0], own, by_combo, moves, float(costs.robot_social[all_d]))
    world.game_ends_at = float("inf")
    world.pending = DecisionRequest(
        scenario=cfg.scenario,
        seed=world.seed,
        decision_index=len(world.decisions),
        conflict_index=conflict.index,
        game_index=conflict.games,
        sim_time=round(world.time, 9),
        features=features(conflict, robot, own[0]),
        opponents=tuple(conflict.opponents),
        urgent=cfg.mission.urgent,
        robot_costs_by_combination=by_combo,
    )
    return world.pending


def draw_opponent_move(
    world: World, conflict: MicroConflict, pid: int, k: int, robot: Array, own: Array
) -> str:
    crowd, cfg = world.crowd, world.config.crowd
    u = float(world.rng.random())  # drawn for every strategy, so draws never depend on it
    belief = fictitious_belief(
        conflict.robot_c.get(pid, 0), conflict.robot_d.get(pid, 0), cfg.dove_prior
    )
    return choose_move(
        STRATEGIES[int(crowd.strategy[k])],
        robot=robot,
        own=own,
        belief=belief,
        rationality=cfg.rationality,
        status=float(crowd.status[k]),
        assertiveness=float(crowd.assertiveness[k]),
        opponent_status=float(crowd.perceived_robot_status[k]),
        u=u,
    )


def apply_decision(world: World, move: Move) -> None:
    """Play the pending game: the robot's move and the opponents' drawn moves, for tau."""
    conflict, game = world.conflict, world.game
    assert conflict is not None and game is not None
    world.decisions.append(move)
    world.robot_move = move
    conflict.games += 1
    world.game_ends_at = world.time + world.config.game.tau
    index_of = {int(pid): k for k, pid in enumerate(world.crowd.ids)}
    for pid, their_move in zip(conflict.opponents, game.opponent_moves, strict=True):
        counts = conflict.robot_c if move == "C" else conflict.robot_d
        counts[pid] = counts.get(pid, 0) + 1
        k = index_of[pid]
        world.crowd.yield_until[k] = world.game_ends_at if their_move == "C" else 0.0
        world.crowd.aside[k] = step_aside(world, k) if their_move == "C" else 0.0


def step_aside(world: World, k: int) -> Array:
    """A yielding pedestrian steps sideways, away from the robot's line of travel."""
    heading = np.array([np.cos(world.robot_heading), np.sin(world.robot_heading)])
    normal = np.array([-heading[1], heading[0]])
    side = float(np.dot(world.ped_pos[k] - world.robot_pos, normal))
    aside: Array = normal * (STEP_ASIDE_SPEED if side >= 0 else -STEP_ASIDE_SPEED)
    return aside


def track_social_cost(world: World) -> None:
    """The robot's social cost right now (what it pays inside the crowd's zones)."""
    conflict = world.conflict
    if conflict is None or world.crowd.size == 0:
        return
    cfg = world.config
    gap = box_circle_distance(
        world.robot_pos,
        world.robot_heading,
        cfg.robot.length / 2,
        cfg.robot.width / 2,
        world.ped_pos,
        cfg.crowd.radius,
    )
    heading = headings(world.ped_vel, world.crowd.heading)
    cost = intrusion_cost(gap, heading, world.ped_vel, world.robot_pos - world.ped_pos, cfg.zones)
    conflict.max_social = max(conflict.max_social, float(cost.sum()))


def play_crowd_games(world: World) -> None:
    """Pedestrian–pedestrian games: each player yields (stands for tau) or walks on."""
    crowd, cfg = world.crowd, world.config
    active = (crowd.state != DWELLING) & (crowd.yield_until <= world.time)
    if world.conflict is not None:
        for pid in world.conflict.opponents:
            active &= crowd.ids != pid
    a, b, tables = conflicting_pairs(world.ped_pos, crowd.intent, crowd.heading, active, cfg)
    if len(a) == 0:
        return
    tau = cfg.game.tau
    own_a = tables[:, 0].transpose(0, 2, 1).copy()
    own_b = tables[:, 1].copy()
    own_a[:, :, 0] += PEDESTRIAN_MISSION_WEIGHT * tau
    own_b[:, :, 0] += PEDESTRIAN_MISSION_WEIGHT * tau
    u = world.rng.random(2 * len(a))
    players = np.concatenate([a, b])
    yields = pedestrian_moves(
        crowd.strategy[players],
        np.concatenate([own_a, own_b]),
        np.concatenate([own_b.transpose(0, 2, 1), own_a.transpose(0, 2, 1)]),
        crowd.status[players],
        crowd.assertiveness[players],
        np.concatenate([crowd.status[b], crowd.status[a]]),
        u,
        cfg,
    )
    crowd.yield_until[players[yields]] = world.time + tau
    crowd.aside[players[yields]] = 0.0

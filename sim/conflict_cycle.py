"""The robot's micro-conflict life cycle: detect, play games, resolve (DESIGN §2.5, §2.5a).

Functions of ``(episode, statics)``; the crowd's own games go on beside the robot's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.conflicts import Game, MicroConflict, features, game_tables
from sim.crowd import DWELLING
from sim.crowd_games import conflicting_pairs, pedestrian_moves
from sim.dynamics import steps_per
from sim.episode import Episode, Statics, mission_cost_now, time_delay
from sim.features import DecisionRequest, Move
from sim.lookahead import Scene, headings, pair_dd_social, price_rollouts
from sim.steering import step_aside
from sim.strategies import STRATEGIES, choose_move, fictitious_belief
from sim.zones import box_circle_distance, charged_cost

Array = NDArray[np.float64]
SCENE_RADIUS = 8.0  # m: pedestrians farther from the robot do not enter a look-ahead
DETECTION_MARGIN = 2.0  # m beyond the detection radius whose walkers still steer the (D, D) test
AHEAD_HALF_ANGLE_DEG = 100.0  # opponents are within this angle of the robot's heading
PEDESTRIAN_MISSION_WEIGHT = 1.0  # cost per s of delay of a pedestrian's (non-urgent) mission


@dataclass(frozen=True)
class PlayedGame:
    """A game as priced and as the world then played it (for tests and calibration)."""

    conflict_index: int
    game_index: int
    robot_move: str
    opponent_moves: str
    priced_social: float  # the robot's social cost of the joint move played, by look-ahead
    priced_delay: float  # s the look-ahead said the robot loses
    executed_social: float  # the largest social cost the robot was charged while playing
    executed_delay: float  # s the robot lost against cruise speed while playing
    hawk_dove: bool  # RDC < RCC and RCD < RDD
    flat_c_row: bool  # RCC == RCD


def check_games(episode: Episode, statics: Statics) -> DecisionRequest | None:
    """Called before every physics step: the crowd's games, then the robot's."""
    cfg = statics.config
    if episode.steps % steps_per(cfg.game.crowd_game_interval, cfg.dt) == 0:
        play_crowd_games(episode, statics)
    detect = episode.steps % steps_per(cfg.game.detection_interval, cfg.dt) == 0
    if episode.game is not None:
        # What the robot pays is sampled as the look-ahead samples it (tau / samples).
        if episode.steps % steps_per(cfg.game.tau / cfg.game.samples, cfg.dt) == 0:
            track_social_cost(episode, statics)
        if episode.time + 1e-9 < episode.game_ends_at:
            return None
        finish_game(episode, statics)
        return next_game(episode, statics)
    if not detect or episode.time + 1e-9 < cfg.game.first_game_after_s:
        return None
    opponents = conflict_candidates(episode, statics)
    if not opponents:
        return None
    start_conflict(episode, statics, opponents)
    return start_game(episode, statics)


def scene_of(
    episode: Episode, statics: Statics, radius: float = SCENE_RADIUS
) -> tuple[Scene, NDArray[np.int64]]:
    """The look-ahead's view: the robot and the pedestrians within ``radius`` m, copied."""
    near = np.nonzero(np.hypot(*(episode.ped_pos - episode.robot_pos).T) < radius)[0]
    cfg, crowd = statics.config, episode.crowd
    grids = statics.grids
    scene = Scene(
        robot_pos=episode.robot_pos.copy(),
        robot_heading=episode.robot_heading,
        robot_path=np.vstack([episode.robot_pos, episode.navigator.path[1:]]),
        ped_pos=episode.ped_pos[near].copy(),
        ped_vel=episode.ped_vel[near].copy(),
        ped_heading=crowd.heading[near].copy(),
        ped_target=crowd.target[near].copy(),
        ped_pref_speed=crowd.pref_speed[near].copy(),
        ped_walking=crowd.state[near] != DWELLING,
        ped_factor=crowd.yield_factor[near].copy(),
        ped_aside=crowd.aside[near].copy(),
        ped_yield_left=np.maximum(crowd.yield_until[near] - episode.time, 0.0),
        ped_defy_left=np.maximum(crowd.defy_until[near] - episode.time, 0.0),
        flow=grids.target_flow,
        resolution=grids.pedestrian.resolution,
        crowd=cfg.crowd,
        robot=cfg.robot,
    )
    return scene, near


def conflict_candidates(episode: Episode, statics: Statics) -> list[int]:
    """Ids of walking pedestrians ahead whose (D, D) game with the robot costs, largest first.

    A dwelling shopper is an obstacle, not a player; stopping cannot give way to someone
    behind the robot.
    """
    cfg = statics.config
    scene, near = scene_of(episode, statics, cfg.game.detection_radius + DETECTION_MARGIN)
    if scene.size == 0:
        return []
    disp = scene.ped_pos - scene.robot_pos
    dist = np.hypot(disp[:, 0], disp[:, 1])
    along = disp[:, 0] * np.cos(scene.robot_heading) + disp[:, 1] * np.sin(scene.robot_heading)
    ahead = along >= np.cos(np.radians(AHEAD_HALF_ANGLE_DEG)) * dist
    eligible = (dist < cfg.game.detection_radius) & ahead & scene.ped_walking
    if not eligible.any():
        return []
    values = np.where(
        eligible, pair_dd_social(scene, cfg.zones, cfg.game.tau, cfg.game.samples), 0.0
    )
    order = np.argsort(-values, kind="stable")
    ids = [int(episode.crowd.ids[near[k]]) for k in order if values[k] > 0]
    return ids[: cfg.game.max_opponents]


def start_conflict(episode: Episode, statics: Statics, opponents: list[int]) -> None:
    cfg = statics.config
    nd = int((np.hypot(*(episode.ped_pos - episode.robot_pos).T) <= cfg.game.nd_radius).sum())
    conflict = MicroConflict(
        index=len(episode.conflicts),
        opponents=opponents,
        started_at=episode.time,
        nd=nd,
        delta_mission=mission_cost_now(episode, statics),
        td=time_delay(episode, statics),
        delta_smax=episode.largest_social,
    )
    episode.conflicts.append(conflict)
    episode.conflict = conflict
    track_social_cost(episode, statics)


def next_game(episode: Episode, statics: Statics) -> DecisionRequest | None:
    """After a game: resolve the conflict once its pedestrian's (D, D) costs nothing again.

    A micro-conflict is the robot's with one pedestrian, its principal; others in conflict
    with the robot at the same time join its games as further opponents (n players) and
    leave them as they come and go.  When the principal's pair (D, D) game has no social
    cost left the conflict is resolved; anyone still in conflict starts a new one.
    """
    conflict = episode.conflict
    assert conflict is not None
    principal = conflict.opponents[0]
    candidates = conflict_candidates(episode, statics)
    if principal not in candidates or conflict.games >= statics.config.game.max_games:
        close_conflict(episode)
        return None
    others = [pid for pid in candidates if pid != principal]
    conflict.opponents = [principal, *others][: statics.config.game.max_opponents]
    return start_game(episode, statics)


def close_conflict(episode: Episode) -> None:
    conflict = episode.conflict
    if conflict is None:
        return
    episode.largest_social = max(episode.largest_social, conflict.max_social)
    episode.conflict, episode.game, episode.robot_move = None, None, None


def start_game(episode: Episode, statics: Statics) -> DecisionRequest:
    """Price the game by look-ahead, draw the opponents' moves, ask for the robot's."""
    cfg = statics.config
    conflict = episode.conflict
    assert conflict is not None
    scene, near = scene_of(episode, statics)
    index_of = {int(episode.crowd.ids[k]): n for n, k in enumerate(near)}
    conflict.opponents = [i for i in conflict.opponents if i in index_of]
    local = [index_of[i] for i in conflict.opponents]
    game = cfg.game
    costs = price_rollouts(scene, local, cfg.zones, game.tau, game.samples, game.rollout_substeps)
    td = time_delay(episode, statics)
    robot, own, by_combo = game_tables(costs, td, cfg.mission, PEDESTRIAN_MISSION_WEIGHT)
    all_d = costs.combos.index("D|" + "D" * len(local))
    if conflict.delta_social is None:
        conflict.delta_social = float(costs.robot_social[all_d])
    moves = tuple(
        draw_opponent_move(episode, statics, conflict, pid, int(near[n]), robot, own[k])
        for k, (pid, n) in enumerate(zip(conflict.opponents, local, strict=True))
    )
    episode.game = Game(
        robot, own[0], own, by_combo, moves, float(costs.robot_social[all_d]), costs
    )
    episode.game_ends_at = float("inf")
    episode.pending = DecisionRequest(
        scenario=cfg.scenario,
        seed=episode.seed,
        decision_index=len(episode.decisions),
        conflict_index=conflict.index,
        game_index=conflict.games,
        sim_time=round(episode.time, 9),
        features=features(conflict, robot, own[0]),
        opponents=tuple(conflict.opponents),
        urgent=cfg.mission.urgent,
        robot_costs_by_combination=by_combo,
    )
    return episode.pending


def draw_opponent_move(
    episode: Episode,
    statics: Statics,
    conflict: MicroConflict,
    pid: int,
    k: int,
    robot: Array,
    own: Array,
) -> str:
    crowd, cfg = episode.crowd, statics.config.crowd
    draw = float(episode.rng.random())  # drawn for every strategy, so draws never depend on it
    if cfg.patience_games and conflict.mutual_yields.get(pid, 0) >= cfg.patience_games:
        return "D"  # after giving way to a robot that gave way too, it walks on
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
        u=draw,
    )


def apply_decision(episode: Episode, statics: Statics, move: Move) -> None:
    """Play the pending game: the robot's move and the opponents' drawn moves, for tau."""
    conflict, game = episode.conflict, episode.game
    assert conflict is not None and game is not None
    crowd, cfg = episode.crowd, statics.config
    episode.decisions.append(move)
    episode.robot_move = move
    conflict.games += 1
    episode.game_ends_at = episode.time + cfg.game.tau
    episode.game_started_at = episode.time
    episode.game_odometer = episode.odometer
    episode.game_social = 0.0
    index_of = {int(pid): k for k, pid in enumerate(crowd.ids)}
    for pid, their_move in zip(conflict.opponents, game.opponent_moves, strict=True):
        counts = conflict.robot_c if move == "C" else conflict.robot_d
        counts[pid] = counts.get(pid, 0) + 1
        k = index_of[pid]
        yields = their_move == "C"
        crowd.yield_until[k] = episode.game_ends_at if yields else 0.0
        crowd.yield_factor[k] = cfg.crowd.yield_speed_factor if yields else 1.0
        crowd.defy_until[k] = 0.0 if yields else episode.game_ends_at
        crowd.aside[k] = (
            step_aside(
                episode.robot_pos,
                episode.robot_heading,
                episode.ped_pos[k],
                cfg.crowd.step_aside_speed,
            )
            if yields
            else 0.0
        )


def finish_game(episode: Episode, statics: Statics) -> None:
    """Record the game as priced and as played; the robot's move ends."""
    game, conflict = episode.game, episode.conflict
    assert game is not None and conflict is not None
    cfg = statics.config
    combo = f"{episode.robot_move}|{''.join(game.opponent_moves)}"
    for pid, their_move in zip(conflict.opponents, game.opponent_moves, strict=True):
        both_yielded = episode.robot_move == "C" and their_move == "C"
        conflict.mutual_yields[pid] = conflict.mutual_yields.get(pid, 0) + 1 if both_yielded else 0
    n = game.costs.combos.index(combo)
    r = game.robot
    episode.played.append(
        PlayedGame(
            conflict_index=conflict.index,
            game_index=conflict.games - 1,
            robot_move=str(episode.robot_move),
            opponent_moves="".join(game.opponent_moves),
            priced_social=float(game.costs.robot_social[n]),
            priced_delay=float(game.costs.robot_delay[n]),
            executed_social=episode.game_social,
            executed_delay=cfg.game.tau
            - (episode.odometer - episode.game_odometer) / cfg.robot.cruise_speed,
            hawk_dove=bool(r[1, 0] < r[0, 0] and r[0, 1] < r[1, 1]),
            flat_c_row=bool(r[0, 0] == r[0, 1]),
        )
    )
    episode.game, episode.robot_move = None, None


def track_social_cost(episode: Episode, statics: Statics) -> None:
    """What the robot is charged right now for entering the crowd's zones (same rule)."""
    conflict = episode.conflict
    if conflict is None or episode.crowd.size == 0:
        return
    cfg = statics.config
    gap = box_circle_distance(
        episode.robot_pos,
        episode.robot_heading,
        cfg.robot.length / 2,
        cfg.robot.width / 2,
        episode.ped_pos,
        cfg.crowd.radius,
    )
    heading = headings(episode.ped_vel, episode.crowd.heading)
    robot_vel = np.zeros(2) if episode.robot_move == "C" else episode.robot_vel
    cost = float(
        charged_cost(
            gap, heading, episode.ped_vel, episode.robot_pos - episode.ped_pos, robot_vel, cfg.zones
        ).sum()
    )
    if episode.robot_move is not None and episode.time > episode.game_started_at + 1e-9:
        conflict.max_social = max(conflict.max_social, cost)
        episode.game_social = max(episode.game_social, cost)


def play_crowd_games(episode: Episode, statics: Statics) -> None:
    """Pedestrian–pedestrian games: a yielding player slows down for tau, the other walks on.

    They go on while the robot plays; only the robot's current opponents sit them out.
    """
    crowd, cfg = episode.crowd, statics.config
    active = (crowd.state != DWELLING) & (crowd.yield_until <= episode.time)
    if episode.conflict is not None:
        active &= ~np.isin(crowd.ids, episode.conflict.opponents)
    a, b, tables = conflicting_pairs(episode.ped_pos, crowd.intent, crowd.heading, active, cfg)
    if len(a) == 0:
        return
    tau = cfg.game.tau
    delay = (1.0 - cfg.crowd.crowd_yield_factor) * tau
    own_a = tables[:, 0].transpose(0, 2, 1).copy()
    own_b = tables[:, 1].copy()
    own_a[:, :, 0] += PEDESTRIAN_MISSION_WEIGHT * delay
    own_b[:, :, 0] += PEDESTRIAN_MISSION_WEIGHT * delay
    draws = episode.rng.random(2 * len(a))
    players = np.concatenate([a, b])
    yields = pedestrian_moves(
        crowd.strategy[players],
        np.concatenate([own_a, own_b]),
        np.concatenate([own_b.transpose(0, 2, 1), own_a.transpose(0, 2, 1)]),
        crowd.status[players],
        crowd.assertiveness[players],
        np.concatenate([crowd.status[b], crowd.status[a]]),
        draws,
        cfg,
    )
    crowd.yield_until[players[yields]] = episode.time + tau
    crowd.yield_factor[players[yields]] = cfg.crowd.crowd_yield_factor
    crowd.aside[players[yields]] = 0.0

"""The rules that make the robot's games carry the paper's trade-off (DESIGN §2.3, §2.5a).

Each test names the rule it checks; the last ones check the model against its purpose
over seeds: giving way buys social calm at a price in time.
"""

from __future__ import annotations

import dataclasses
import statistics
from typing import Any

import numpy as np
import pytest

from sim import DecisionRequest, EpisodeEnd, World, bot_operator, conflict_cycle, run_episode
from sim.config import scenario_config
from sim.conflict_cycle import conflict_candidates
from sim.crowd import DWELLING
from sim.dynamics import steps_per
from sim.steering import desired_velocities

QUICK = dict(time_limit_s=40.0)


def quiet(config):
    """The same world without steering noise: only the games' own draws remain."""
    return dataclasses.replace(config, crowd=dataclasses.replace(config.crowd, noise=0.0))


def test_the_crowd_warms_up_and_no_game_starts_before_one_second():
    early = 0  # seeds with a walker already in conflict with the robot at t = 0
    for seed in range(16):
        world = World(scenario_config("b", **QUICK)).reset(seed=seed)
        crowd = world.crowd
        walking = crowd.state != DWELLING
        # After the warm-up the walkers move and have intents (cones exist at t = 0).
        assert world.time == 0.0
        assert np.hypot(*world.ped_vel[walking].T).mean() > 0.5
        assert np.hypot(*crowd.intent[walking].T).min() > 0.0
        early += bool(conflict_candidates(world.episode, world.statics))
        event = world.advance(max_steps=steps_per(1.0, world.dt))
        assert event is None or (isinstance(event, DecisionRequest) and event.sim_time >= 1.0)
    # The rule is exercised: in some seeds a game would start at once without it.
    assert early > 0


def test_a_bot_run_is_reproduced_by_its_own_seed():
    config = scenario_config("b", time_limit_s=25.0)
    bot = bot_operator("noisy-best-response", seed=0)
    batch = [run_episode(config, seed, bot)[1] for seed in range(3)]
    alone = run_episode(config, 2, bot_operator("noisy-best-response", seed=0))[1]
    assert len(alone) > 3
    assert [r["label"] for r in alone] == [r["label"] for r in batch[2]]


def test_a_dwelling_shopper_is_an_obstacle_not_a_player():
    world = World(scenario_config("b", **QUICK)).reset(seed=3)
    seen = 0
    marked = dwellers_near = 0
    nav = world.episode.navigator
    while seen < 30 and isinstance(event := world.advance(), DecisionRequest):
        index = {int(pid): k for k, pid in enumerate(world.crowd.ids)}
        assert all(world.crowd.state[index[pid]] != DWELLING for pid in event.opponents)
        # In the world's own plan the cells of nearby dwellers cost what an obstacle costs.
        costs = nav.planner.costs
        near = np.hypot(*(world.ped_pos - world.robot_pos).T) < 5.0
        for x, y in world.ped_pos[near & (world.crowd.state == DWELLING)]:
            dwellers_near += 1
            marked += costs[nav.grid.cell_of(x, y)] == world.config.robot.dweller_cell_cost
        world.decide("C")
        seen += 1
    assert seen > 5
    assert dwellers_near > 5 and marked / dwellers_near >= 0.9
    # The planner routes round dwellers: their cells cost more than a walker's.
    nav = world.episode.navigator
    dweller = np.array([[20.0, 15.0]])
    assert nav.crowd_costs(np.zeros((0, 2)), dweller).max() > nav.crowd_costs(dweller).max()


def test_crowd_games_go_on_while_the_robot_plays():
    world = World(scenario_config("b", **QUICK)).reset(seed=1)
    episode = world.episode
    during = 0
    while not isinstance(event := world.advance(max_steps=1), EpisodeEnd):
        if isinstance(event, DecisionRequest):
            world.decide("C")
            continue
        if episode.game is None or episode.conflict is None:
            continue
        tau = world.config.game.tau
        # A crowd game played just before this step (the clock has since moved on by dt).
        fresh = np.isclose(episode.crowd.yield_until, episode.time - world.dt + tau)
        fresh &= ~np.isin(episode.crowd.ids, episode.conflict.opponents)
        during += int(fresh.sum())
    assert during > 0


def test_priced_is_played_with_crowd_noise_off():
    """The executed game's costs equal the priced costs of the joint move played.

    Tolerance: the look-ahead keeps the plan it was given and follows it exactly, the
    world repairs its plan every 0.4 s and follows a carrot 0.75 m ahead, so the robot's
    delay agrees within 0.35 s and its social cost within 2 + 25 % in at least 80 % of
    the games; a robot that stands (C) pays nothing and loses the whole tau, exactly.
    """
    config = quiet(scenario_config("a", crowd_size=6, time_limit_s=60.0))
    close = total = 0
    for seed in range(5):
        world = World(config).reset(seed=seed)
        k = 0
        while not isinstance(world.advance(), EpisodeEnd):
            world.decide("D" if k % 2 else "C")
            k += 1
        for game in world.episode.played:
            total += 1
            if game.robot_move == "C":
                assert game.priced_social == game.executed_social == 0.0
                assert game.priced_delay == pytest.approx(game.executed_delay, abs=1e-9)
            delay_ok = abs(game.priced_delay - game.executed_delay) <= 0.35
            social_ok = abs(game.priced_social - game.executed_social) <= 2.0 + 0.25 * max(
                game.priced_social, game.executed_social
            )
            close += delay_ok and social_ok
    assert total >= 10
    assert close / total >= 0.8


def test_priced_is_played_closely_in_a_dense_crowd(monkeypatch):
    """The same in the dense crowd, closer, and for the principal opponent's side too.

    The tolerance above lets through a look-ahead whose steering is not the world's (the
    robot's D priced without its safety stop, a pedestrian's C priced as stopping dead:
    ``test_rules_are_load_bearing``).  Here, in 6 crossings of b with crowd noise off and
    the robot playing C and D in turn: in D games the robot's delay must agree within
    0.1 s and its social cost within 1 + 10 % in at least 88 % of the games, and in all
    games the principal's delay (its progress along its route, as the look-ahead
    measures it) within 0.1 s in at least 80 %.  Measured when written: 93 % and 90 %
    (82 games); with the look-ahead's robot lacking its safety stop 77 %, with C priced
    as stopping dead 82 % and 69 %.
    """
    started: dict[str, Any] = {}
    principal: list[tuple[float, float]] = []  # (priced, executed) delay of each game
    real_apply, real_finish = conflict_cycle.apply_decision, conflict_cycle.finish_game

    def apply_decision(episode, statics, move):
        k = int(np.nonzero(episode.crowd.ids == episode.conflict.opponents[0])[0][0])
        grids, crowd = statics.grids, episode.crowd
        intended = desired_velocities(
            grids.target_flow,
            grids.pedestrian.resolution,
            crowd.target[k : k + 1],
            episode.ped_pos[k : k + 1],
            crowd.pref_speed[k : k + 1],
            crowd.state[k : k + 1] != DWELLING,
        )[0]
        started.update(k=k, pos=episode.ped_pos[k].copy(), intended=intended)
        real_apply(episode, statics, move)

    def finish_game(episode, statics):
        game, k, intended = episode.game, started["k"], started["intended"]
        combo = f"{episode.robot_move}|{''.join(game.opponent_moves)}"
        speed = float(np.hypot(*intended))
        if speed > 1e-6:
            progress = float((episode.ped_pos[k] - started["pos"]) @ intended) / speed
            executed = max(statics.config.game.tau - progress / speed, 0.0)
            priced = float(game.costs.opponent_delay[game.costs.combos.index(combo), 0])
            principal.append((priced, executed))
        real_finish(episode, statics)

    monkeypatch.setattr(conflict_cycle, "apply_decision", apply_decision)
    monkeypatch.setattr(conflict_cycle, "finish_game", finish_game)
    config = quiet(scenario_config("b", time_limit_s=30.0))
    driving = []
    for seed in range(6):
        world = World(config).reset(seed=seed)
        k = 0
        while not isinstance(world.advance(), EpisodeEnd):
            world.decide("D" if k % 2 else "C")
            k += 1
        driving += [g for g in world.episode.played if g.robot_move == "D"]
    robot_close = [
        abs(g.priced_delay - g.executed_delay) <= 0.1
        and abs(g.priced_social - g.executed_social)
        <= 1.0 + 0.1 * max(g.priced_social, g.executed_social)
        for g in driving
    ]
    principal_close = [abs(p - e) <= 0.1 for p, e in principal]
    assert len(driving) >= 20 and len(principal) >= 40
    assert np.mean(robot_close) >= 0.88
    assert np.mean(principal_close) >= 0.8


def crossings(scenario: str, operator: str, seeds: range) -> list[dict]:
    return [run_episode(scenario_config(scenario), s, bot_operator(operator, s))[0] for s in seeds]


@pytest.fixture(scope="module")
def sparse_runs() -> dict[str, list[dict]]:
    return {op: crossings("a", op, range(4)) for op in ("hawk", "dove", "best-response")}


def test_giving_way_buys_social_calm(sparse_runs):
    social = {
        op: statistics.median(m["social_cost"] for m in runs) for op, runs in sparse_runs.items()
    }
    assert social["dove"] < social["best-response"] < social["hawk"]


def test_pushing_on_wins_time(sparse_runs):
    time = {
        op: statistics.median(m["mission_time_s"] for m in runs) for op, runs in sparse_runs.items()
    }
    assert time["hawk"] < time["dove"]
    assert time["best-response"] < time["dove"]


def test_many_of_the_robots_games_are_hawk_dove_shaped(sparse_runs):
    runs = sparse_runs["best-response"]
    games = sum(m["decisions"] for m in runs)
    shaped = sum(m["hawk_dove_games"] for m in runs)
    assert games > 10 and shaped / games >= 0.1

"""The rules that make the robot's games carry the paper's trade-off (DESIGN §2.3, §2.5a).

Each test names the rule it checks; the last ones check the model against its purpose
over seeds: giving way buys social calm at a price in time.
"""

from __future__ import annotations

import dataclasses
import statistics

import numpy as np
import pytest

from sim import DecisionRequest, EpisodeEnd, World, bot_operator, run_episode
from sim.config import scenario_config
from sim.crowd import DWELLING

QUICK = dict(time_limit_s=40.0)


def quiet(config):
    """The same world without steering noise: only the games' own draws remain."""
    return dataclasses.replace(config, crowd=dataclasses.replace(config.crowd, noise=0.0))


def test_the_crowd_warms_up_and_no_game_starts_before_one_second():
    for seed in range(4):
        world = World(scenario_config("b", **QUICK)).reset(seed=seed)
        crowd = world.crowd
        walking = crowd.state != DWELLING
        # After the warm-up the walkers move and have intents (cones exist at t = 0).
        assert world.time == 0.0
        assert np.hypot(*world.ped_vel[walking].T).mean() > 0.5
        assert np.hypot(*crowd.intent[walking].T).min() > 0.0
        event = world.advance()
        assert isinstance(event, DecisionRequest)
        assert event.sim_time >= 1.0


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
    while seen < 30 and isinstance(event := world.advance(), DecisionRequest):
        index = {int(pid): k for k, pid in enumerate(world.crowd.ids)}
        assert all(world.crowd.state[index[pid]] != DWELLING for pid in event.opponents)
        world.decide("C")
        seen += 1
    assert seen > 5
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

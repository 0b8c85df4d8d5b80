"""Nobody waits for ever: a pedestrian walks on after giving way to a robot that gave way too.

Without this rule a dove robot and polite walkers can stand before each other until the
conflict's game cap (the "politeness deadlock" of issue 11's first calibration).
"""

from __future__ import annotations

import dataclasses

from sim import DecisionRequest, EpisodeEnd, World, bot_operator
from sim.config import WorldConfig, scenario_config


def longest_mutual_wait(config: WorldConfig, seeds: range) -> int:
    """Longest run of games of one conflict in which the robot and its principal both gave way."""
    longest = 0
    for seed in seeds:
        world = World(config).reset(seed=seed)
        bot = bot_operator("dove", seed)
        while not isinstance(event := world.advance(), EpisodeEnd):
            assert isinstance(event, DecisionRequest)
            world.decide(bot.decide(event))
        run, last_conflict = 0, None
        for game in world.episode.played:
            mutual = game.robot_move == "C" and game.opponent_moves[0] == "C"
            same = game.conflict_index == last_conflict
            run = (run + 1 if same else 1) if mutual else 0
            last_conflict = game.conflict_index
            longest = max(longest, run)
    return longest


def with_patience(games: int) -> WorldConfig:
    config = scenario_config("b", time_limit_s=45.0)
    crowd = dataclasses.replace(config.crowd, patience_games=games)
    return dataclasses.replace(config, crowd=crowd)


def test_a_pedestrian_walks_on_after_two_mutual_waits():
    assert with_patience(2).crowd.patience_games == scenario_config("b").crowd.patience_games
    assert longest_mutual_wait(with_patience(2), range(3)) == 2


def test_without_patience_the_dove_robot_and_walkers_wait_longer():
    # The rule is what ends those waits: switched off, runs of mutual giving way grow longer.
    assert longest_mutual_wait(with_patience(0), range(3)) > 3

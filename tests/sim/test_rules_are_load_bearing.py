"""Each rule of issue 11 is load-bearing: switched off, the test that checks it fails.

Issue 11, "Done means 1": each rule of the trade-off model has a test that fails without
it.  Here every rule is switched off in turn (``tests.sim.mutations``) and the very test
that checks it is run again: it must fail.  The same tests pass with the rules on in
their own modules (test_games, test_tradeoff, test_operators, test_contact_shove); the
look-ahead checks, which take milliseconds, are also run here with the rule on.

| rule | test that checks it | switched off by |
|---|---|---|
| 1 whoever enters pays | test_games: a standing robot pays nothing | ``standing_share`` 1 |
| 1 (in the world) | test_tradeoff: priced is played (a C game costs 0) | ``standing_share`` 1 |
| 2 pedestrians see the robot | test_games: walk around a standing robot | robot avoidance 0 |
| 3 the safety layer | test_games: stops before a standing shopper | safety factor 1 |
| 3 (in the world) | test_contact_shove: no shove > 5 cm | (it fails only with all layers off) |
| 4 priced = played | test_tradeoff: priced is played closely | another steering in the look-ahead |
| 5 dwellers are obstacles | test_tradeoff: a dweller is an obstacle | players; planner |
| 6 the crowd keeps living | test_tradeoff: crowd games go on; warm-up | skipped; none; t = 0 |
| 8 bots seeded per run | test_tradeoff, test_operators: seeded per run | a carried generator |
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import sim.conflict_cycle
import sim.dynamics
import sim.operators
from sim.config import CrowdConfig, RobotConfig, ZoneConfig, scenario_config
from sim.episode import Episode, Statics
from sim.lookahead import Scene
from tests.sim import mutations, scenes, test_games, test_operators, test_tradeoff


def fails(check: Callable[[], None]) -> None:
    with pytest.raises(AssertionError) as failure:
        check()
    print(f"{check.__name__}: {str(failure.value).splitlines()[0][:160]}")


def world_configs(monkeypatch: pytest.MonkeyPatch, **switches: Any) -> None:
    """test_tradeoff's worlds are built with the given switches (``mutations.world``)."""
    monkeypatch.setattr(
        test_tradeoff,
        "scenario_config",
        lambda *args, **kwargs: mutations.world(scenario_config(*args, **kwargs), **switches),
    )


# -- rule 1: whoever enters pays -------------------------------------------------------


def test_rule_1_a_standing_robot_pays_for_walkers_once_standing_agents_pay(monkeypatch):
    test_games.test_a_standing_robot_pays_nothing_for_a_pedestrian_who_walks_into_it()
    monkeypatch.setattr(test_games, "ZONES", mutations.standing_agents_pay(ZoneConfig()))
    fails(test_games.test_a_standing_robot_pays_nothing_for_a_pedestrian_who_walks_into_it)


def test_rule_1_in_the_world_a_robot_playing_c_is_charged_once_standing_agents_pay(monkeypatch):
    world_configs(monkeypatch, zones=mutations.standing_agents_pay)
    fails(test_tradeoff.test_priced_is_played_with_crowd_noise_off)


# -- rule 2: pedestrians see the robot ---------------------------------------------------


def test_rule_2_blind_pedestrians_walk_into_a_standing_robot(monkeypatch):
    test_games.test_pedestrians_walk_around_a_standing_robot()
    monkeypatch.setattr(scenes, "CrowdConfig", lambda: mutations.blind_to_the_robot(CrowdConfig()))
    fails(test_games.test_pedestrians_walk_around_a_standing_robot)


# -- rule 3: the safety layer ------------------------------------------------------------


def test_rule_3_without_the_safety_layer_the_robot_drives_into_a_standing_shopper(monkeypatch):
    test_games.test_the_safety_layer_stops_the_robot_before_a_standing_shopper()
    monkeypatch.setattr(
        scenes, "RobotConfig", lambda: mutations.without_safety_layer(RobotConfig())
    )
    fails(test_games.test_the_safety_layer_stops_the_robot_before_a_standing_shopper)
    fails(test_games.test_head_on_encounter_is_a_hawk_dove_game_and_dd_stops_the_robot)


# -- rule 4: priced = played -------------------------------------------------------------


def look_ahead_with(
    monkeypatch: pytest.MonkeyPatch,
    *,
    crowd: Callable[[CrowdConfig], CrowdConfig] | None = None,
    robot: Callable[[RobotConfig], RobotConfig] | None = None,
) -> None:
    """The look-ahead prices with other steering than the world then plays."""
    real_scene_of = sim.conflict_cycle.scene_of

    def scene_of(episode: Episode, statics: Statics, *args: float) -> tuple[Scene, object]:
        scene, near = real_scene_of(episode, statics, *args)
        return dataclasses.replace(
            scene,
            crowd=crowd(scene.crowd) if crowd else scene.crowd,
            robot=robot(scene.robot) if robot else scene.robot,
        ), near

    monkeypatch.setattr(sim.conflict_cycle, "scene_of", scene_of)


def test_rule_4_a_look_ahead_without_the_safety_stop_is_not_what_is_played(monkeypatch):
    look_ahead_with(monkeypatch, robot=mutations.without_safety_layer)
    fails(lambda: test_tradeoff.test_priced_is_played_closely_in_a_dense_crowd(monkeypatch))


def test_rule_4_a_look_ahead_pricing_c_as_standing_still_is_not_what_is_played(monkeypatch):
    look_ahead_with(monkeypatch, crowd=mutations.pedestrians_c_as_standing_still)
    fails(lambda: test_tradeoff.test_priced_is_played_closely_in_a_dense_crowd(monkeypatch))


# -- rule 5: dwelling shoppers are obstacles, not players ----------------------------------


def test_rule_5_dwellers_made_players_are_caught(monkeypatch):
    monkeypatch.setattr(sim.conflict_cycle, "DWELLING", -1)  # nobody dwells, to the games
    fails(test_tradeoff.test_a_dwelling_shopper_is_an_obstacle_not_a_player)


def test_rule_5_a_planner_that_treats_dwellers_as_walkers_is_caught(monkeypatch):
    def replan(episode: Episode) -> None:
        near = np.hypot(*(episode.ped_pos - episode.robot_pos).T) < sim.dynamics.PLANNING_RADIUS
        episode.navigator.replan(episode.robot_pos, episode.ped_pos[near], np.zeros((0, 2)))

    monkeypatch.setattr(sim.dynamics, "replan", replan)
    fails(test_tradeoff.test_a_dwelling_shopper_is_an_obstacle_not_a_player)


# -- rule 6: the crowd keeps living ---------------------------------------------------------


def test_rule_6_crowd_games_skipped_while_the_robot_plays_are_caught(monkeypatch):
    real = sim.conflict_cycle.play_crowd_games

    def play_crowd_games(episode: Episode, statics: Statics) -> None:
        if episode.conflict is None:
            real(episode, statics)

    monkeypatch.setattr(sim.conflict_cycle, "play_crowd_games", play_crowd_games)
    fails(test_tradeoff.test_crowd_games_go_on_while_the_robot_plays)


def test_rule_6_a_crowd_without_warm_up_is_caught(monkeypatch):
    world_configs(monkeypatch, warmup_s=0.0)
    fails(test_tradeoff.test_the_crowd_warms_up_and_no_game_starts_before_one_second)


def test_rule_6_a_game_before_one_second_is_caught(monkeypatch):
    world_configs(monkeypatch, game=mutations.games_from_the_start)
    fails(test_tradeoff.test_the_crowd_warms_up_and_no_game_starts_before_one_second)


# -- rule 8: bots seeded per run ------------------------------------------------------------


def test_rule_8_a_generator_carried_from_run_to_run_is_caught(monkeypatch):
    monkeypatch.setattr(sim.operators.Noisy, "decide", mutations.flip_with_a_carried_generator)
    fails(test_operators.test_noisy_flips_at_its_rate_and_is_seeded_per_run)
    fails(test_tradeoff.test_a_bot_run_is_reproduced_by_its_own_seed)

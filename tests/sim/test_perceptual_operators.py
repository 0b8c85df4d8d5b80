"""Perceptual operators: they decide from the drawn scene alone, seeded per run and person."""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from sim import World, run_episode, scenario_config
from sim.features import FEATURE_NAMES, DecisionRequest
from sim.operators import Operator, bot_operator
from sim.perceptual_operators import (
    PerceptualOperator,
    perceptual_operator,
    perceptual_profile,
)
from sim.perceptual_scene import NEAR_M, Scene, read_scene

Prompt = tuple[DecisionRequest, dict[str, Any]]


@pytest.fixture(scope="module")
def prompts() -> list[Prompt]:
    """Real prompts (request and the snapshot the page draws) from crossings of b and c."""
    out: list[Prompt] = []
    for scenario, seed in (("b", 11), ("c", 12), ("c", 13)):
        world = World(scenario_config(scenario)).reset(seed=seed)
        taken = len(out)
        while len(out) < taken + 20:
            event = world.advance()
            if not isinstance(event, DecisionRequest):
                break
            out.append((event, world.snapshot()))
            world.decide("C" if event.game_index % 2 else "D")
    assert len(out) >= 30
    return out


def _pedestrian(pid: int, x: float, y: float, vx: float, vy: float) -> dict[str, Any]:
    speed = math.hypot(vx, vy)
    cone = {"radius": 3.0 * speed, "half_angle": math.radians(30)} if speed > 0.1 else None
    return {
        "id": pid,
        "x": x,
        "y": y,
        "heading": math.atan2(vy, vx),
        "vx": vx,
        "vy": vy,
        "radius": 0.25,
        "dwelling": False,
        "zones": {"personal": 0.46, "social": 1.22, "rear_factor": 1.5, "cone": cone},
    }


def _snapshot(opponent_x: float, *, urgent: bool = True) -> dict[str, Any]:
    """The robot at the origin heading +x along its path; opponent 7 walking towards it."""
    return {
        "t": 30.0,
        "robot": {
            "x": 0.0,
            "y": 0.0,
            "vx": 1.0,
            "vy": 0.0,
            "width": 0.6,
            "path": [[0.0, 0.0], [10.0, 0.0]],
        },
        "pedestrians": [
            _pedestrian(7, opponent_x, 0.0, -1.0, 0.0),
            _pedestrian(8, 1.0, 2.0, 0.0, 1.0),  # near, walking away, cone off the path
            _pedestrian(9, 20.0, 20.0, 0.0, 0.0),  # far, standing: no cone
        ],
        "conflict": {"index": 0, "game": 0, "opponents": [7], "principal": 7},
        "mission": {
            "urgent": urgent,
            "clock_s": 30.0,
            "delay_s": 6.0,
            "cost": 123.0,
            "time_limit_s": 240.0,
        },
        "costs": {"social": 55.0, "mission": 123.0, "contacts": 0},
    }


def _request(snapshot: dict[str, Any], seed: int = 5, index: int = 0, **features: float):
    values = dict.fromkeys(FEATURE_NAMES, 1.0) | features
    return DecisionRequest(
        scenario="b",
        seed=seed,
        decision_index=index,
        conflict_index=0,
        game_index=0,
        sim_time=float(snapshot["t"]),
        features=values,
        opponents=tuple(snapshot["conflict"]["opponents"]),
        urgent=bool(snapshot["mission"]["urgent"]),
    )


def _decide(operator: PerceptualOperator, request: DecisionRequest, snapshot: dict[str, Any]):
    operator.see(snapshot)
    return operator.decide(request)


def test_the_scene_is_read_off_the_drawing():
    scene = read_scene(_snapshot(4.0), (7,))
    assert scene.distance_m == pytest.approx(4.0 - 0.25 - 0.3)
    assert scene.closing_speed == pytest.approx(2.0)  # both at 1 m/s, head on
    assert scene.cone_on_path is True
    assert scene.people_near == 1  # 8 at 2.2 m; 7 at 4 m is beyond NEAR_M
    assert scene.opponents == 1
    assert scene.clock_fraction == pytest.approx(30 / 240)
    assert scene.urgent is True and scene.delay_s == 6.0


def test_a_cone_that_misses_the_path_and_an_opening_gap():
    snapshot = _snapshot(4.0)
    snapshot["pedestrians"][0] = _pedestrian(7, 4.0, 3.0, 1.0, 0.0)  # beside, walking on
    scene = read_scene(snapshot, (7,))
    assert scene.cone_on_path is False
    assert scene.closing_speed == pytest.approx(0.0, abs=1e-9)
    snapshot["pedestrians"][0] = _pedestrian(7, 4.0, 0.0, 2.0, 0.0)  # ahead, faster
    assert read_scene(snapshot, (7,)).closing_speed == pytest.approx(-1.0)
    gone = _snapshot(4.0)
    gone["pedestrians"].pop(0)  # the opponent is no longer drawn: far, no cone
    assert read_scene(gone, (7,)).distance_m == 50.0


def test_people_near_counts_every_pedestrian_within_reach():
    snapshot = _snapshot(NEAR_M - 0.01)
    assert read_scene(snapshot, (7,)).people_near == 2
    assert read_scene(_snapshot(NEAR_M + 0.5), (7,)).people_near == 1


def test_a_payoff_the_page_does_not_show_leaves_the_move_unchanged(prompts: list[Prompt]):
    """Done means 1: every feature, payoff and undrawn cost changed; same moves, same RTs."""
    for participant in range(6):
        for request, snapshot in prompts:
            before = perceptual_operator(participant, seed=3)
            move = _decide(before, request, snapshot)
            changed = dataclasses.replace(
                request,
                features={name: 1000.0 + 7.0 * k for k, name in enumerate(FEATURE_NAMES)},
                robot_costs_by_combination={"C|D": 1e6, "D|C": -1e6},
            )
            hidden = copy.deepcopy(snapshot)
            hidden["costs"] = {"social": 1e9, "mission": 1e9, "contacts": 99}
            hidden["mission"]["cost"] = 1e9
            after = perceptual_operator(participant, seed=3)
            assert _decide(after, changed, hidden) == move
            assert after.last_reaction_time_ms == before.last_reaction_time_ms
            assert after.last_scene == before.last_scene


def test_moving_the_opponent_closer_changes_the_move(prompts: list[Prompt]):
    """Done means 1: the same draw, the principal opponent moved halfway to the robot."""
    flips, lowered = 0, 0
    for participant in range(12):
        for request, snapshot in prompts:
            closer = copy.deepcopy(snapshot)
            principal = next(
                p for p in closer["pedestrians"] if p["id"] == request.principal_opponent
            )
            robot = closer["robot"]
            principal["x"] = (principal["x"] + robot["x"]) / 2
            principal["y"] = (principal["y"] + robot["y"]) / 2
            far, near = perceptual_operator(participant), perceptual_operator(participant)
            far_move, near_move = _decide(far, request, snapshot), _decide(near, request, closer)
            assert near.last_scene is not None and far.last_scene is not None
            assert near.last_scene.distance_m < far.last_scene.distance_m
            p_far = far.profile.p_defect(far.last_scene)
            p_near = near.profile.p_defect(near.last_scene)
            lowered += p_near < p_far
            if far_move != near_move:
                assert (far_move, near_move) == ("D", "C")  # closer only ever means give way
                flips += 1
    assert flips >= 5
    assert lowered >= 0.8 * 12 * len(prompts)


def test_the_clock_the_banner_and_the_delay_push_towards_keeping_going():
    profile = perceptual_profile(0, seed=1)
    calm = read_scene(_snapshot(6.0, urgent=False), (7,))
    urgent = dataclasses.replace(calm, urgent=True)
    late = dataclasses.replace(urgent, delay_s=30.0)
    crowded = dataclasses.replace(calm, people_near=6)
    in_the_way = dataclasses.replace(calm, cone_on_path=True, closing_speed=2.5)
    assert profile.score(calm) < profile.score(urgent) < profile.score(late)
    assert profile.score(crowded) < profile.score(calm)
    assert profile.score(in_the_way) < profile.score(dataclasses.replace(calm, cone_on_path=False))


def test_traits_are_drawn_per_participant_and_seed():
    a, b = perceptual_profile(0, seed=0), perceptual_profile(1, seed=0)
    assert a == perceptual_profile(0, seed=0)
    assert a.traits() != b.traits() and a != perceptual_profile(0, seed=1)
    lapses = [perceptual_profile(k).lapse for k in range(50)]
    assert min(lapses) >= 0.03 and max(lapses) <= 0.12
    with pytest.raises(ValueError):
        perceptual_profile(-1)


def test_moves_depend_only_on_the_run_seed_and_the_operator(prompts: list[Prompt]):
    def moves(operator: PerceptualOperator, run_seed: int) -> list[str]:
        return [_decide(operator, dataclasses.replace(r, seed=run_seed), s) for r, s in prompts]

    first = moves(perceptual_operator(2, seed=4), 100)
    other_history = perceptual_operator(2, seed=4)
    moves(other_history, 7)  # it played another run first
    assert moves(other_history, 100) == first
    assert moves(perceptual_operator(2, seed=4), 101) != first
    assert moves(perceptual_operator(2, seed=4, stream=1), 100) != first
    request, snapshot = prompts[0]
    again = perceptual_operator(2, seed=4)
    assert _decide(again, request, snapshot) == _decide(again, request, snapshot)


def test_reaction_times_are_log_normal_and_slower_for_hard_calls():
    profile = perceptual_profile(3, seed=0)
    scene = read_scene(_snapshot(6.0), (7,))
    z = profile.score(scene)
    even = dataclasses.replace(profile, assertiveness=profile.assertiveness - z)  # z = 0
    easy = dataclasses.replace(profile, assertiveness=profile.assertiveness - z + 8.0)
    slow = even.reaction_time_ms(scene, np.random.default_rng(0))
    fast = easy.reaction_time_ms(scene, np.random.default_rng(0))
    assert slow == pytest.approx(fast * (1 + profile.hesitation), rel=1e-3)
    draws = [profile.reaction_time_ms(scene, np.random.default_rng(k)) for k in range(400)]
    assert min(draws) > 0
    log_sd = float(np.std(np.log(draws)))
    assert log_sd == pytest.approx(profile.reaction_sigma, rel=0.15)


def test_it_refuses_to_decide_without_the_prompts_scene():
    snapshot = _snapshot(4.0)
    operator = perceptual_operator(0)
    with pytest.raises(ValueError, match="see"):
        operator.decide(_request(snapshot))
    operator.see(snapshot | {"t": 12.0})
    with pytest.raises(ValueError, match="prompt"):
        operator.decide(_request(snapshot))


def test_the_factory_knows_the_family():
    operator = bot_operator("perceptual:4", seed=2)
    assert isinstance(operator, PerceptualOperator) and isinstance(operator, Operator)
    assert operator.profile == perceptual_profile(4, seed=2)
    assert operator.name == "perceptual-4"
    for bad in ("perceptual:x", "perceptual:-1"):
        with pytest.raises(ValueError, match="perceptual:K"):
            bot_operator(bad)


def test_a_headless_crossing_shows_it_every_prompt():
    config = scenario_config("d")
    _, rows = run_episode(config, 21, perceptual_operator(5, seed=1))
    _, again = run_episode(config, 21, perceptual_operator(5, seed=1))
    assert rows and rows == again
    assert {row["label"] for row in rows} <= {"C", "D"}
    assert isinstance(read_scene(World(config).reset(seed=21).snapshot(), ()), Scene)

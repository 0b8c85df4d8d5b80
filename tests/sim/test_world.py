"""The World's loop, its read-outs and its determinism (DESIGN §2.1)."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from sim import DecisionRequest, EpisodeEnd, World, bot_operator, replay, run_episode
from sim.config import scenario_config
from sim.conflict_cycle import scene_of
from sim.features import FEATURE_NAMES
from sim.lookahead import pair_dd_social

QUICK = dict(crowd_size=30, time_limit_s=60.0)


def moves_for(request: DecisionRequest) -> str:
    """A fixed, state-dependent decision rule used to compare runs."""
    return "C" if request.decision_index % 3 == 0 else "D"


def test_a_crossing_reaches_the_goal_with_decisions_and_metrics():
    metrics, rows = run_episode(scenario_config("b", **QUICK), 3, bot_operator("best-response"))
    assert metrics["outcome"] in ("goal", "timeout")
    assert metrics["decisions"] == len(rows) > 0
    assert metrics["conflicts"] == len(metrics["games_per_conflict"])
    assert sum(metrics["games_per_conflict"]) == len(rows)
    assert all(1 <= g <= 8 for g in metrics["games_per_conflict"])
    for row in rows:
        assert set(FEATURE_NAMES) <= set(row)
        assert all(np.isfinite(row[name]) for name in FEATURE_NAMES)
        assert row["label"] in ("C", "D")


def test_an_empty_market_is_crossed_without_conflicts_on_schedule():
    world = World(scenario_config("a", crowd_size=0)).reset(seed=0)
    event = world.advance()
    assert isinstance(event, EpisodeEnd) and event.outcome == "goal"
    assert event.metrics["conflicts"] == 0
    # No crowd, no delay beyond turning corners of the grid path.
    assert event.metrics["time_delay_s"] < 3.0


def test_each_game_opponent_has_a_costly_dd_and_features_follow_table_1():
    world = World(scenario_config("b", **QUICK)).reset(seed=5)
    seen = 0
    last_conflict = -1
    while seen < 25:
        event = world.advance()
        if not isinstance(event, DecisionRequest):
            break
        scene, near = scene_of(world.episode, world.statics)
        local = [int(np.nonzero(world.crowd.ids[near] == pid)[0][0]) for pid in event.opponents]
        zones, game = world.config.zones, world.config.game
        values = pair_dd_social(scene, zones, game.tau, game.samples)[local]
        assert (values > 0).all()
        if event.conflict_index != last_conflict:
            last_conflict, first_game = event.conflict_index, event
            assert event.game_index == 0
            # The conflict is with the pedestrian of the largest (D, D) social cost ...
            assert values[0] == values.max()
        # ... and stays that pedestrian's for all its games.
        assert event.principal_opponent == first_game.principal_opponent
        # External features are fixed at the start of the conflict.
        for name in ("Nd", "delta_mission", "delta_social", "delta_smax", "td"):
            assert event.features[name] == first_game.features[name]
        world.decide(moves_for(event))
        seen += 1
    assert seen > 5


def test_decide_without_pending_game_is_refused():
    world = World(scenario_config("a", crowd_size=0)).reset(seed=0)
    with pytest.raises(ValueError, match="no game"):
        world.decide("C")
    world = World(scenario_config("b", **QUICK)).reset(seed=1)
    assert isinstance(world.advance(), DecisionRequest)
    with pytest.raises(ValueError, match="'C' or 'D'"):
        world.decide("X")


def test_snapshot_is_json_ready_and_complete():
    world = World(scenario_config("b", **QUICK)).reset(seed=2)
    event = world.advance()
    assert isinstance(event, DecisionRequest)
    snap = json.loads(json.dumps(world.snapshot()))
    assert snap["pending"] is True
    assert snap["conflict"]["principal"] == event.principal_opponent
    assert len(snap["pedestrians"]) == 30
    assert snap["robot"]["length"] == 0.91 and len(snap["robot"]["path"]) >= 2
    assert {"personal", "social", "rear_factor", "cone"} <= set(snap["robot"]["zones"])
    geometry = world.map_geometry()
    assert geometry["width"] == 40 and len(geometry["stalls"]) > 20


def test_replay_rebuilds_the_exact_state():
    config = scenario_config("b", **QUICK)
    world = World(config).reset(seed=11)
    moves, snapshots = [], []
    for _ in range(12):
        event = world.advance()
        if not isinstance(event, DecisionRequest):
            break
        move = moves_for(event)
        world.decide(move)
        moves.append(move)
        snapshots.append(json.dumps(world.snapshot(), sort_keys=True))
    assert len(moves) >= 4
    for k in (1, len(moves) // 2, len(moves)):
        rebuilt = replay(config, 11, moves[:k])
        assert json.dumps(rebuilt.snapshot(), sort_keys=True) == snapshots[k - 1]
    with pytest.raises(ValueError, match="ended"):
        replay(scenario_config("a", crowd_size=0), 0, ["C"])


HASH_SCRIPT = textwrap.dedent(
    """
    import hashlib, json
    from sim import World, DecisionRequest, scenario_config
    world = World(scenario_config("b", crowd_size=30, time_limit_s=40.0)).reset(seed=21)
    hashes = []
    while True:
        event = world.advance()
        if not isinstance(event, DecisionRequest):
            break
        state = json.dumps(world.snapshot(), sort_keys=True).encode()
        hashes.append(hashlib.sha256(state).hexdigest())
        world.decide("C" if event.decision_index % 3 == 0 else "D")
    print(json.dumps(hashes))
    """
)


def test_two_fresh_processes_give_the_same_snapshot_hash_at_every_decision():
    runs = [
        json.loads(
            subprocess.run(
                [sys.executable, "-c", HASH_SCRIPT], capture_output=True, text=True, check=True
            ).stdout
        )
        for _ in range(2)
    ]
    assert len(runs[0]) > 3
    assert runs[0] == runs[1]
    # Sanity: the hash does change from one decision to the next.
    assert len(set(runs[0])) == len(runs[0])
    assert hashlib.sha256(b"").hexdigest() not in runs[0]


def test_a_timeout_is_reported_as_such():
    world = World(scenario_config("b", crowd_size=30, time_limit_s=3.0)).reset(seed=4)
    while True:
        event = world.advance()
        if isinstance(event, EpisodeEnd):
            break
        world.decide("C")
    assert event.outcome == "timeout" and event.metrics["outcome"] == "timeout"
    assert world.metrics()["outcome"] == "timeout"
    assert event.metrics["mission_time_s"] == pytest.approx(3.0, abs=0.05)

"""Issue 11, rule 3, in the real pymunk world: no robot contact shoves a pedestrian > 5 cm.

"The robot cannot drive through people: a safety layer slows/stops it when a body is in
its way; no contact pushes a pedestrian more than a few centimetres."  A few centimetres
is taken as ``BOUND`` = 5 cm.  A hawk robot (always D) crosses the dense market (scenario
b, 40 pedestrians) for each seed; ``tests.sim.shove_meter`` adds up, per pedestrian and
contact episode, how far robot contacts moved it beyond what its own steering explains
(position corrections and the velocity the impulses leave behind).

Measured when written (the model with pedestrians' keep-clear layer, about 54b388c):
30 seeds, 0 robot contacts, largest shove 0 cm.  Without the safety layer alone still 0
contacts in 30 seeds: pedestrians' avoidance of the robot and their keep-clear layer
keep them out of its way, so the property does not rest on the safety layer alone.
Without the safety layer and the keep-clear layer: 2 contacts in 30 seeds (31 and 45 cm);
with pedestrians blind to the robot as well: contacts in 6 of 10 seeds, up to 181 cm.
"""

from __future__ import annotations

import pytest

import sim.dynamics
from sim import EpisodeEnd, World
from sim.config import WorldConfig, scenario_config
from tests.sim import mutations
from tests.sim.shove_meter import ShoveMeter

BOUND = 0.05  # m: "a few centimetres"
SEEDS = range(6)


def hawk_crossing(
    config: WorldConfig, seed: int, monkeypatch: pytest.MonkeyPatch
) -> tuple[EpisodeEnd, ShoveMeter]:
    world = World(config).reset(seed=seed)
    meter = ShoveMeter.attach(world, monkeypatch)
    while not isinstance(event := world.advance(), EpisodeEnd):
        world.decide("D")
    meter.close()
    return event, meter


def largest_shoves(config: WorldConfig, seeds: range) -> dict[int, float]:
    """The largest shove (m) of each seed's hawk crossing."""
    worst = {}
    for seed in seeds:
        with pytest.MonkeyPatch.context() as monkeypatch:
            _, meter = hawk_crossing(config, seed, monkeypatch)
        worst[seed] = meter.largest
    return worst


def test_no_robot_contact_shoves_a_pedestrian_more_than_a_few_centimetres():
    worst = largest_shoves(scenario_config("b", time_limit_s=45.0), SEEDS)
    assert max(worst.values()) <= BOUND, {s: f"{100 * w:.1f} cm" for s, w in worst.items()}


def test_the_shove_meter_only_reads():
    config = scenario_config("b", time_limit_s=20.0)
    with pytest.MonkeyPatch.context() as patch:
        metered, _ = hawk_crossing(config, 2, patch)
    world = World(config).reset(seed=2)
    while not isinstance(event := world.advance(), EpisodeEnd):
        world.decide("D")
    assert event.metrics == metered.metrics


def test_with_nothing_keeping_people_clear_the_robot_shoves_them(monkeypatch):
    """The test above can fail: switch off every layer between the robot and a body."""
    if hasattr(sim.dynamics, "keep_clear_of_robot"):
        monkeypatch.setattr(sim.dynamics, "keep_clear_of_robot", lambda vel, *rest: vel)
    config = mutations.world(
        scenario_config("b", time_limit_s=45.0),
        robot=mutations.without_safety_layer,
        crowd=mutations.blind_to_the_robot,
    )
    episodes = []
    for seed in SEEDS:
        with pytest.MonkeyPatch.context() as patch:
            _, meter = hawk_crossing(config, seed, patch)
        episodes += meter.episodes
    assert max(e.shove for e in episodes) > BOUND
    # Position corrections alone would not see these shoves: the impulses go to velocity.
    assert max(e.position_only for e in episodes) < max(e.shove for e in episodes) / 5

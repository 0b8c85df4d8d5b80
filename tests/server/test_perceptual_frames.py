"""A perceptual bot playing through the server reads the scene a headless one reads.

The server sends lean frames (cm, cm/s, ms; ``server/frames.py``); the bot client decodes
them and shows the snapshot to its operator.  The scene read off the decoded frame must
be the scene read off ``world.snapshot()``, and so must the move.
"""

from __future__ import annotations

import json

from server.frames import FrameDecoder, FrameEncoder, draw_config
from sim import World, scenario_config
from sim.features import DecisionRequest
from sim.perceptual_operators import perceptual_operator
from sim.perceptual_scene import read_scene


def test_decoded_frames_give_the_same_scenes_and_moves():
    config = scenario_config("b")
    world = World(config).reset(seed=17)
    encoder, decoder = FrameEncoder(), FrameDecoder(draw_config(config))
    headless, served = perceptual_operator(3, seed=2), perceptual_operator(3, seed=2)
    prompts = 0
    while prompts < 25:
        event = world.advance(max_steps=5)  # frames between prompts, as the server sends
        snapshot = world.snapshot()
        decoded = decoder.decode(json.loads(encoder.encode(world.frame_view())))
        if event is None:
            continue
        if not isinstance(event, DecisionRequest):
            break
        assert read_scene(decoded, event.opponents) == read_scene(snapshot, event.opponents)
        headless.see(snapshot)
        served.see(decoded)
        move = headless.decide(event)
        assert served.decide(event) == move
        assert served.last_reaction_time_ms == headless.last_reaction_time_ms
        world.decide(move)
        prompts += 1
    assert prompts >= 10

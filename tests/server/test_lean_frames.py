"""Lean frames (server/frames.py): what the page rebuilds is what the sim drew.

A real world runs through games; every snapshot is encoded as the run socket sends it.
The Python decoder and the browser's own ``FrameDecoder`` (static/js/canvas.js, run in
Chromium) rebuild the snapshots, zones and cones derived from the velocities; both must
match ``world.snapshot()`` within the quantisation, and the frames must be small.
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server.frames import FrameDecoder, FrameEncoder, draw_config
from sim import World, scenario_config

CANVAS_JS = Path(__file__).resolve().parents[2] / "static" / "js" / "canvas.js"
POSITION_TOLERANCE = 0.0051  # metres: centimetre quantisation
ANGLE_TOLERANCE = 0.00051  # radians: milliradian quantisation


def recorded_frames(n: int = 240) -> tuple[dict[str, Any], list[str], list[dict[str, Any]]]:
    """(draw block, lean frames, the sim's snapshots) for ``n`` frames of a real run."""
    config = scenario_config("a", crowd_size=15)
    world = World(config).reset(seed=11)
    encoder = FrameEncoder()
    frames, snapshots = [], []
    for i in range(n):
        world.advance(max_steps=1 + i % 3)
        snapshot = world.snapshot()
        frames.append(encoder.encode(world.frame_view()))  # as the run socket encodes
        snapshots.append(snapshot)
        if world.pending is not None:
            world.decide("CD"[i % 2])
        if world.done:
            break
    return draw_config(config), frames, snapshots


def snapshot_view(snapshot: dict[str, Any]) -> dict[str, Any]:
    """A ``world.snapshot()`` rearranged as ``World.frame_view()`` gives it (robot first):
    the reference the view is held to."""
    agents = [snapshot["robot"], *snapshot["pedestrians"]]
    rows = [
        (a["x"], a["y"], a["heading"], a["vx"], a["vy"], 1.0 if a.get("dwelling") else 0.0)
        for a in agents
    ]
    mission = snapshot["mission"]
    return {
        "t": snapshot["t"],
        "step": snapshot["step"],
        "done": snapshot["done"],
        "ids": [a["id"] for a in agents],
        "agents": np.array(rows, dtype=float).reshape(-1, 6),
        "path": snapshot["robot"]["path"],
        "conflict": snapshot["conflict"],
        "pending": snapshot["pending"],
        "mission": {"delay_s": mission["delay_s"], "cost": mission["cost"]},
        "costs": snapshot["costs"],
    }


def test_a_frame_from_the_view_is_the_frame_from_the_snapshot():
    """The socket encodes ``World.frame_view()`` (no per-agent dicts); byte for byte the
    frame of the snapshot, also when pedestrians leave and new ones enter (``gone``)."""
    world = World(scenario_config("b")).reset(seed=3)
    from_view, from_snapshot = FrameEncoder(), FrameEncoder()
    kinds = {"agents": 0, "gone": 0, "path": 0}
    for i in range(600):
        world.advance(max_steps=1 + i % 3)
        frame = from_view.encode(world.frame_view())
        assert frame == from_snapshot.encode(snapshot_view(world.snapshot())), f"frame {i}"
        kinds = {key: count + (f'"{key}":' in frame) for key, count in kinds.items()}
        if world.pending is not None:
            world.decide("CD"[i % 2])
    assert kinds["gone"] >= 1 and kinds["path"] >= 10 and kinds["agents"] >= 500, kinds


@pytest.fixture(scope="module")
def recording() -> tuple[dict[str, Any], list[str], list[dict[str, Any]]]:
    return recorded_frames()


def close(a: float, b: float, tolerance: float) -> bool:
    return abs(a - b) <= tolerance


def assert_agent_matches(drawn: dict[str, Any], sim: dict[str, Any], cone_time: float) -> None:
    assert drawn["id"] == sim["id"]
    assert close(drawn["x"], sim["x"], POSITION_TOLERANCE)
    assert close(drawn["y"], sim["y"], POSITION_TOLERANCE)
    turn = (drawn["heading"] - sim["heading"] + math.pi) % (2 * math.pi) - math.pi
    assert abs(turn) <= ANGLE_TOLERANCE
    assert close(drawn["vx"], sim["vx"], POSITION_TOLERANCE)
    assert close(drawn["vy"], sim["vy"], POSITION_TOLERANCE)
    zones, expected = drawn["zones"], sim["zones"]
    for key in ("personal", "social", "rear_factor"):
        assert close(zones[key], expected[key], 1e-4), key
    speed = math.hypot(sim["vx"], sim["vy"])
    if expected["cone"] is None or zones["cone"] is None:
        # only an agent within a quantum of the cone's minimum speed may differ
        if (expected["cone"] is None) != (zones["cone"] is None):
            assert abs(speed - math.hypot(drawn["vx"], drawn["vy"])) < 0.01
        return
    assert close(zones["cone"]["radius"], expected["cone"]["radius"], cone_time * 0.0075)
    assert close(zones["cone"]["half_angle"], expected["cone"]["half_angle"], 1e-4)


def assert_snapshot_matches(drawn: dict[str, Any], sim: dict[str, Any], cone_time: float) -> None:
    assert close(drawn["t"], sim["t"], 0.0006) and drawn["step"] == sim["step"]
    assert (drawn["done"], drawn["pending"]) == (sim["done"], sim["pending"])
    assert drawn["conflict"] == sim["conflict"]
    assert_agent_matches(drawn["robot"], sim["robot"], cone_time)
    assert (drawn["robot"]["length"], drawn["robot"]["width"]) == (
        sim["robot"]["length"],
        sim["robot"]["width"],
    )
    assert len(drawn["robot"]["path"]) == len(sim["robot"]["path"])
    for (x, y), (sx, sy) in zip(drawn["robot"]["path"], sim["robot"]["path"], strict=True):
        assert close(x, sx, POSITION_TOLERANCE) and close(y, sy, POSITION_TOLERANCE)
    assert [p["id"] for p in drawn["pedestrians"]] == [p["id"] for p in sim["pedestrians"]]
    for ped, expected in zip(drawn["pedestrians"], sim["pedestrians"], strict=True):
        assert_agent_matches(ped, expected, cone_time)
        assert ped["radius"] == expected["radius"] and ped["dwelling"] == expected["dwelling"]
    mission = drawn["mission"]
    assert mission["urgent"] == sim["mission"]["urgent"]
    assert mission["time_limit_s"] == sim["mission"]["time_limit_s"]
    assert close(mission["delay_s"], sim["mission"]["delay_s"], 0.051)
    assert close(mission["clock_s"], sim["mission"]["clock_s"], 0.0006)


def test_the_python_decoder_rebuilds_the_sims_snapshots(recording: Any) -> None:
    draw, frames, snapshots = recording
    decoder = FrameDecoder(draw)
    games = 0
    for frame, snapshot in zip(frames, snapshots, strict=True):
        assert_snapshot_matches(
            decoder.decode(json.loads(frame)), snapshot, draw["zones"]["cone_time"]
        )
        games += snapshot["conflict"] is not None
    assert games > 0  # the recording crosses conflicts, so highlights are compared too


def test_frames_are_lean(recording: Any) -> None:
    _, frames, snapshots = recording
    lean = [len(frame.encode()) for frame in frames]
    full = [len(json.dumps(s, separators=(",", ":"))) for s in snapshots]
    assert statistics.median(lean) <= 1500
    assert statistics.median(lean) * 5 <= statistics.median(full)
    assert max(lean[1:]) < lean[0] * 1.5  # only the first frame carries the whole path
    for i in range(1, len(frames)):  # the plan is sent only when it was replanned
        replanned = snapshots[i]["robot"]["path"] != snapshots[i - 1]["robot"]["path"]
        assert replanned or '"path"' not in frames[i]


@pytest.mark.browser
def test_the_browsers_decoder_derives_the_sims_zones_and_cones(
    recording: Any, chromium_path: str
) -> None:
    from playwright.sync_api import sync_playwright

    draw, frames, snapshots = recording
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=chromium_path, args=["--no-sandbox", "--disable-gpu"]
        )
        try:
            page = browser.new_page()
            page.set_content("<!doctype html><title>frames</title>")
            source = CANVAS_JS.read_text() + "\nwindow.FrameDecoder = FrameDecoder;\n"
            page.add_script_tag(content=source, type="module")
            page.wait_for_function("() => window.FrameDecoder !== undefined")
            drawn = page.evaluate(
                """([draw, frames]) => {
                    const decoder = new window.FrameDecoder(draw);
                    return frames.map((f) => decoder.decode(JSON.parse(f)));
                }""",
                [draw, frames],
            )
        finally:
            browser.close()
    python = FrameDecoder(draw)
    for shown, frame, snapshot in zip(drawn, frames, snapshots, strict=True):
        assert_snapshot_matches(shown, snapshot, draw["zones"]["cone_time"])
        assert_same_zones(shown, python.decode(json.loads(frame)))


def assert_same_zones(shown: dict[str, Any], twin: dict[str, Any]) -> None:
    """The browser and the Python twin derive the same zones from the same frame."""
    for left, right in zip([shown["robot"], *shown["pedestrians"]],
                           [twin["robot"], *twin["pedestrians"]], strict=True):  # fmt: skip
        lc, rc = left["zones"].pop("cone"), right["zones"].pop("cone")
        assert left["zones"] == right["zones"]
        assert (lc is None) == (rc is None)
        if lc is not None:
            assert math.isclose(lc["radius"], rc["radius"], rel_tol=1e-12)
            assert lc["half_angle"] == rc["half_angle"]

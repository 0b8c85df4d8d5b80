"""A participant completes a short study in Chromium with real key presses.

Consent, instructions, the practice run and a study run, deciding every game with the C
and D keys; then the stored and exported rows must be exactly those decisions, with the
reaction times the page measured and the 13 features an independent replay computes.
Mid-conflict, the canvas pixels must show the personal spaces and a movement cone; the
screenshot is kept in ``artifacts/screenshots/``.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import pytest

import study
from sim import DecisionRequest, World, scenario_config
from sim.features import FEATURE_NAMES

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "screenshots"
OVERRIDES = {"*": {"crowd_size": 25, "time_limit_s": 10.0}}  # meets people within seconds
WAIT_MS = 60_000

PROMPT_OR_SCREEN = """() => {
  const shown = (id) => !document.getElementById(id).hidden;
  const g = window.giveway;
  const ready = g.pending && g.pending.shownAt !== null && !g.pending.sent;
  if (shown("prompt") && ready) return "prompt";
  if (shown("screen-between")) return "between";
  if (shown("screen-complete")) return "complete";
  return false;
}"""

# Canvas pixels at world points (x, y), read back from the canvas itself.
PIXELS = """(points) => {
  const r = window.giveway.renderer;
  return points.map(([x, y]) => {
    const [cx, cy] = r.toCanvas(x, y);
    const [bx, by] = [cx * r.pixelRatio, cy * r.pixelRatio]; // CSS -> buffer pixels
    return Array.from(r.ctx.getImageData(Math.round(bx), Math.round(by), 1, 1).data);
  });
}"""


def make_study(live_server: Any) -> tuple[int, str]:
    with live_server.sessions() as session:
        created = study.create_study(
            session,
            name="browser",
            scenarios=["a"],
            practice=True,
            consent_text="I agree to drive a simulated robot.",
            instructions="Cross the market.",
            crowd_overrides=OVERRIDES,
        )
        [(_, token)] = study.create_participants(session, study_id=created.id, n=1)
    return created.id, token


def body_extent(agent: dict[str, Any]) -> float:
    return agent["length"] / 2 if "length" in agent else agent["radius"]


def zone_points(agent: dict[str, Any]) -> list[tuple[float, float]]:
    """Points in the agent's personal space, just outside its body, all around it."""
    reach = body_extent(agent) + 0.5 * agent["zones"]["personal"] / agent["zones"]["rear_factor"]
    return [
        (agent["x"] + reach * math.cos(a), agent["y"] + reach * math.sin(a))
        for a in (2 * math.pi * k / 12 for k in range(12))
    ]


def cone_points(snapshot: dict[str, Any]) -> list[tuple[float, float]]:
    """Points inside some agent's movement cone and outside everyone's social space."""
    agents = [snapshot["robot"], *snapshot["pedestrians"]]
    points = []
    for agent in agents:
        cone = agent["zones"]["cone"]
        if not cone or cone["radius"] < 1.5:
            continue
        axis = math.atan2(agent["vy"], agent["vx"])
        for fraction in (0.7, 0.8, 0.9):
            for offset in (-0.5, 0.0, 0.5):
                angle = axis + offset * cone["half_angle"]
                distance = fraction * cone["radius"]
                points.append(
                    (
                        agent["x"] + distance * math.cos(angle),
                        agent["y"] + distance * math.sin(angle),
                    )
                )
    return [p for p in points if all(outside_social(p, other) for other in agents)]


def outside_social(point: tuple[float, float], agent: dict[str, Any]) -> bool:
    reach = body_extent(agent) + agent["zones"]["social"] + 0.3
    return math.hypot(point[0] - agent["x"], point[1] - agent["y"]) > reach


def is_zone(rgba: list[int]) -> bool:  # personal/social orange-yellow over anything light
    return rgba[0] > rgba[2] + 60


def is_cone(rgba: list[int]) -> bool:  # the cone's blue over the floor or a stall
    return rgba[2] > rgba[0] + 40


def check_conflict_canvas(page: Any) -> None:
    snapshot = page.evaluate("() => window.giveway.frames.at(-1).snapshot")
    assert snapshot["pending"] and snapshot["conflict"] is not None
    by_id = {p["id"]: p for p in snapshot["pedestrians"]}
    opponent = by_id[snapshot["conflict"]["principal"]]
    for agent in (opponent, snapshot["robot"]):
        pixels = page.evaluate(PIXELS, zone_points(agent))
        assert sum(map(is_zone, pixels)) >= 8, (agent, pixels)
    cones = cone_points(snapshot)
    assert cones, "nobody was walking fast enough to have a cone"
    pixels = page.evaluate(PIXELS, cones)
    assert sum(map(is_cone, pixels)) >= 0.6 * len(pixels), pixels
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "participant-conflict.png"), full_page=True)
    page.locator("#market").screenshot(path=str(ARTIFACTS / "participant-conflict-canvas.png"))


def play_study(page: Any) -> list[dict[str, Any]]:
    """Plays every run with alternating keys; returns the page's acknowledged decisions."""
    checked = False
    keys = "cd"
    while True:
        page.wait_for_function(PROMPT_OR_SCREEN, timeout=WAIT_MS)
        screen = page.evaluate(PROMPT_OR_SCREEN)
        if screen == "complete":
            break
        if screen == "between":
            page.click("#next-button")
            page.wait_for_selector("#screen-run:not([hidden])")
            continue
        if not checked:
            check_conflict_canvas(page)
            checked = True
        done = page.evaluate("() => window.giveway.decisions.length")
        page.wait_for_timeout(120)  # a human-ish pause, so reaction times are not ~0
        page.keyboard.press(keys[done % 2])
        page.wait_for_function(f"() => window.giveway.decisions.length > {done}", timeout=WAIT_MS)
    assert checked, "the study ended without a single game"
    return list(page.evaluate("() => window.giveway.decisions"))


def replayed_features(scenario: str, seed: int, moves: list[str]) -> list[dict[str, float]]:
    """The 13 features of each game, computed again by an independent replay."""
    world = World(scenario_config(scenario, **OVERRIDES["*"]))
    world.reset(seed=seed)
    features = []
    for move in moves:
        event = world.advance()
        assert isinstance(event, DecisionRequest)
        features.append(event.features)
        world.decide(move)
    return features


def test_a_participant_completes_a_study_with_the_keyboard(live_server: Any, page: Any) -> None:
    study_id, token = make_study(live_server)
    page.goto(f"{live_server.url}/p/{token}")
    page.wait_for_selector("#screen-consent:not([hidden])")
    assert "I agree to drive" in page.inner_text("#consent-text")
    page.check("#consent-check")
    page.click("#consent-button")
    page.wait_for_selector("#screen-instructions:not([hidden])")
    assert "Practice" in page.inner_text("#start-button")
    page.click("#start-button")

    decisions = play_study(page)
    code = page.inner_text("#completion-code")
    assert code.startswith("GW-")
    assert page.inner_text("#progress-label") == "2 of 2 runs done"

    with live_server.sessions() as session:
        participant = study.participant_for_token(session, token=token)
        assert participant is not None and participant.completion_code == code
        runs = {
            run.position: run for run in study.participant_runs(session, participant=participant)
        }
        rows = list(study.decision_rows(session, study_id=study_id, include_practice=True))
        buffer = io.StringIO()
        study.write_csv(study.decision_rows(session, study_id=study_id), buffer)
    made = [(d["run_index"], d["decision_index"], d["move"], float(d["reaction_time_ms"]))
            for d in decisions]  # fmt: skip
    position_of = {run.id: position for position, run in runs.items()}
    assert [
        (position_of[r["run"]], i, r["label"], r["reaction_time_ms"])
        for i, r in zip([m[1] for m in made], rows, strict=True)
    ] == made
    assert all(r["decided_by"] == "human" and r["reaction_time_ms"] >= 100 for r in rows)
    for position, run in runs.items():
        mine = [r for r in rows if r["run"] == run.id]
        moves = [r["label"] for r in mine]
        expected = replayed_features(run.scenario, run.seed, moves)
        assert [{n: r[n] for n in FEATURE_NAMES} for r in mine] == expected, position
        assert run.status == "finished"

    exported = list(csv.DictReader(io.StringIO(buffer.getvalue())))  # practice left out
    study_rows = [r for r in rows if runs[0].id != r["run"]]
    assert len(exported) == len(study_rows)
    for line, row in zip(exported, study_rows, strict=True):
        assert line["label"] == row["label"]
        assert float(line["reaction_time_ms"]) == row["reaction_time_ms"]
        assert [float(line[n]) for n in FEATURE_NAMES] == [row[n] for n in FEATURE_NAMES]

"""`giveway simulate` end to end: summary, JSON, decisions CSV and SVG."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from sim.features import FEATURE_NAMES

GIVEWAY = [sys.executable, "-m", "server.cli"]


def test_simulate_writes_json_decisions_and_svg(tmp_path: Path):
    out = subprocess.run(
        [
            *GIVEWAY,
            "simulate",
            "--scenario",
            "b",
            "--operator",
            "best-response",
            "--runs",
            "2",
            "--seed",
            "4",
            "--crowd-size",
            "30",
            "--json",
            str(tmp_path / "runs.json"),
            "--decisions",
            str(tmp_path / "d.csv"),
            "--svg",
            str(tmp_path / "first.svg"),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "giveway simulate" in out.stdout
    runs = json.loads((tmp_path / "runs.json").read_text())
    assert [r["seed"] for r in runs] == [4, 5]
    keys = {
        "scenario",
        "seed",
        "outcome",
        "mission_time_s",
        "time_delay_s",
        "conflicts",
        "games_per_conflict",
        "social_cost",
        "contacts",
        "decisions",
    }
    assert all(keys <= set(r) for r in runs)
    with (tmp_path / "d.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == sum(r["decisions"] for r in runs)
    assert set(FEATURE_NAMES) | {"label", "scenario", "conflict_index", "game_index"} <= set(
        rows[0]
    )
    assert {row["label"] for row in rows} <= {"C", "D"}
    root = ET.parse(tmp_path / "first.svg").getroot()
    assert root.tag.endswith("svg")


def test_simulate_rejects_unknown_scenario_and_operator():
    for args in (["--scenario", "z"], ["--operator", "nobody"]):
        out = subprocess.run([*GIVEWAY, "simulate", *args], capture_output=True, text=True)
        assert out.returncode == 2
        assert "unknown" in out.stderr.lower()
        assert "Traceback" not in out.stderr

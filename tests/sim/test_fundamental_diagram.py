"""The crowd's speed-density measurement (bench/fundamental_diagram.py) on known trajectories.

PedPy runs for real here: the figures below are what its Voronoi cells give.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pedpy
import pytest
from shapely.geometry import Point, box

from bench import fundamental_diagram as fd
from sim import World, scenario_config
from sim.market import load_map


def lattice(frames: int, moving_rows: str = "all", standers_walk: bool = False) -> pd.DataFrame:
    """Pedestrians 1 m apart on a 20 m x 10 m floor; rows walk at 1 m/s along x.

    ``moving_rows="even"``: odd rows stand still, flagged as dwelling unless
    ``standers_walk`` (walkers held up).
    """
    rows = []
    pid = 0
    for j in range(10):
        moves = moving_rows == "all" or j % 2 == 0
        for i in range(13):
            for f in range(frames):
                x = 2.5 + i + (f * fd.FRAME_INTERVAL_S if moves else 0.0)
                rows.append((pid, f, x, 0.5 + j, moves or standers_walk))
            pid += 1
    return pd.DataFrame(rows, columns=["id", "frame", "x", "y", "walking"])


def test_weidmann_curve_at_known_densities() -> None:
    # By hand: 1.34 * (1 - exp(-1.913 * (1/1 - 1/5.4))) = 1.34 * (1 - exp(-1.5587)) = 1.058
    assert float(fd.weidmann_speed(1.0)) == pytest.approx(1.058, abs=1e-3)
    assert float(fd.weidmann_speed(0.05)) == pytest.approx(1.34, abs=1e-6)
    assert float(fd.weidmann_speed(5.4)) == pytest.approx(0.0, abs=1e-12)
    assert float(fd.weidmann_speed(0.0)) == pytest.approx(1.34)
    v = fd.weidmann_speed(np.array([0.2, 0.5, 1.0, 2.0]))
    assert np.all(np.diff(v) < 0)


def test_a_unit_lattice_walking_at_one_metre_per_second() -> None:
    """Unit Voronoi squares: density 1 /m², speed 1 m/s, in every frame with a speed."""
    floor = box(0, 0, 20, 10)
    areas = {"middle": pedpy.MeasurementArea(box(6, 3, 10, 7))}
    samples = fd.area_samples(lattice(30), floor, areas)
    # BORDER_EXCLUDE: no speed within 5 frames of either end of a trajectory.
    assert sorted(samples["frame"]) == list(range(5, 25))
    assert samples["density"].to_numpy() == pytest.approx(1.0, abs=1e-9)
    assert samples["speed"].to_numpy() == pytest.approx(1.0, abs=1e-9)
    assert (samples["slow"] == 0.0).all()


def test_dwellers_occupy_space_but_have_no_speed() -> None:
    """Half the rows stand (dwelling): the density still counts them, the speed does not."""
    floor = box(0, 0, 20, 10)
    areas = {"middle": pedpy.MeasurementArea(box(6, 2, 10, 8))}
    samples = fd.area_samples(lattice(30, moving_rows="even"), floor, areas)
    assert len(samples) == 20
    # One pedestrian per m² on average: without the dwellers it would be 0.5.
    assert samples["density"].between(0.85, 1.15).all()
    # Only walkers are averaged: with the dwellers it would be about 0.5.
    assert samples["speed"].to_numpy() == pytest.approx(1.0, abs=1e-9)
    assert (samples["slow"] == 0.0).all()


def test_walkers_held_up_slow_the_area_down() -> None:
    """The same crowd, but the standing rows are walkers held up: half of them are slow."""
    floor = box(0, 0, 20, 10)
    areas = {"middle": pedpy.MeasurementArea(box(6, 2, 10, 8))}
    samples = fd.area_samples(lattice(30, moving_rows="even", standers_walk=True), floor, areas)
    assert samples["speed"].between(0.4, 0.6).all()
    assert samples["slow"].between(0.4, 0.6).all()
    assert samples["speed"].to_numpy() == pytest.approx(1.0 - samples["slow"].to_numpy())


def test_a_lone_walker_counts_once_in_the_area() -> None:
    """One pedestrian whose cut-off cell lies inside the area: density 1/A(M), whatever the cell."""
    floor = box(0, 0, 20, 20)
    traj = pd.DataFrame(
        [(1, f, 5.0 + 0.12 * f, 10.0, True) for f in range(20)],
        columns=["id", "frame", "x", "y", "walking"],
    )
    areas = {"big": pedpy.MeasurementArea(box(2, 5, 18, 15))}
    samples = fd.area_samples(traj, floor, areas)
    assert len(samples) == 10
    assert samples["density"].to_numpy() == pytest.approx(1 / (16 * 10), rel=1e-9)
    assert samples["speed"].to_numpy() == pytest.approx(1.2, abs=1e-9)


def test_pruning_far_pedestrians_changes_no_figure() -> None:
    """Random walkers on the bazaar floor: the same samples with and without pruning."""
    market = load_map("bazaar")
    floor = fd.walkable_polygon(market.width, market.height, market.stalls)
    areas = fd.measurement_areas(fd.BAZAAR_AREAS, floor)
    rng = np.random.default_rng(5)
    start: list[np.ndarray] = []
    while len(start) < 60:
        p = rng.uniform((0.3, 0.3), (39.7, 29.7))
        if floor.buffer(-0.3).contains(Point(p)):
            start.append(p)
    velocity = rng.normal(0.0, 0.8, (60, 2))
    rows = [
        (k, f, *(start[k] + velocity[k] * 0.1 * f), bool(k % 3))
        for k in range(60)
        for f in range(14)
    ]
    traj = pd.DataFrame(rows, columns=["id", "frame", "x", "y", "walking"])
    pruned = fd.area_samples(traj, floor, areas)
    full = fd.area_samples(traj, floor, areas, prune=False)
    assert len(pruned) > 5
    key = ["area", "frame"]
    pruned, full = (t.sort_values(key).reset_index(drop=True) for t in (pruned, full))
    pd.testing.assert_frame_equal(pruned, full, rtol=1e-9)
    assert len(fd.near_areas(traj, areas)) < len(traj)


def test_speed_density_table_bins_and_verdicts() -> None:
    samples = pd.DataFrame(
        {
            "area": ["m"] * 50,
            "frame": range(50),
            "density": [0.1] * 25 + [0.5] * 20 + [0.9] * 5,
            "speed": [1.2] * 25 + [0.9] * 20 + [1.0] * 5,
            "slow": [0.0] * 25 + [0.5] * 20 + [0.0] * 5,
        }
    )
    table = fd.speed_density_table(samples, edges=(0.0, 0.2, 0.6, 1.0), min_samples=10)
    free, mid, dense = table
    assert free["samples"] == 25 and free["speed"] == pytest.approx(1.2)
    assert free["weidmann"] == pytest.approx(1.34, abs=1e-6)
    assert free["slow_share"] == 0.0 and mid["slow_share"] == 0.5
    assert free["relative_difference"] == pytest.approx(1.2 / 1.34 - 1)
    assert free["ok"] is True  # -10 % and >= 1.1 m/s
    w = float(fd.weidmann_speed(0.5))
    assert mid["relative_difference"] == pytest.approx(0.9 / w - 1)
    assert mid["ok"] is False  # -31 %
    assert dense["samples"] == 5 and dense["judged"] is False and dense["ok"] is None


def test_a_slow_free_flow_misses_even_within_tolerance() -> None:
    row = {"lo": 0.0, "relative_difference": -0.19, "speed": 1.08}
    assert fd.bin_ok(row) is False
    assert fd.bin_ok({**row, "lo": 0.4}) is True


def test_bazaar_measurement_areas_lie_in_aisles() -> None:
    market = load_map("bazaar")
    floor = fd.walkable_polygon(market.width, market.height, market.stalls)
    areas = fd.measurement_areas(fd.BAZAAR_AREAS, floor)
    assert len(areas) == len(fd.BAZAAR_AREAS) >= 5
    assert sum(a.area for a in areas.values()) > 60.0
    with pytest.raises(ValueError, match="not on the walkable floor"):
        fd.measurement_areas({"on a stall": (3.0, 3.0, 5.0, 5.0)}, floor)


def test_the_recorder_reads_a_world_snapshot() -> None:
    world = World(scenario_config("a")).reset(seed=3)
    world.advance(max_steps=30)
    snapshot = world.snapshot()
    recorder = fd.TrajectoryRecorder()
    recorder.record(7, snapshot)
    frame = recorder.frame()
    peds = snapshot["pedestrians"]
    assert len(frame) == len(peds) == scenario_config("a").crowd.size
    assert set(frame["frame"]) == {7}
    assert list(frame["id"]) == [p["id"] for p in peds]
    assert list(frame["walking"]) == [not p["dwelling"] for p in peds]
    assert frame["x"].tolist() == [p["x"] for p in peds]

"""The crowd's speed against density, measured as pedestrian research measures it.

Positions of every pedestrian are recorded every 0.1 s from ``world.snapshot()`` (the
drawing contract, so recording changes nothing in the run). PedPy then computes, per
frame and measurement area (rectangles inside aisles of the bazaar map):

- the **Voronoi density** of all pedestrians (a dwelling shopper occupies space too),
  cells cut off at ``CUTOFF_RADIUS`` and clipped to the walkable floor (market minus
  stalls);
- the **speed of the walking pedestrians**: PedPy's individual speed (displacement over
  ±``SPEED_FRAME_STEP`` frames) averaged over the walking (not dwelling) pedestrians,
  each weighted by the area its Voronoi cell shares with the measurement area (PedPy's
  Voronoi speed, normalised by the walkers' share of the area instead of the whole area,
  so dwellers and cut-off gaps do not count as standing people).

Each area and frame is one sample (density, speed, and the walkers' share under 0.2 m/s,
weighted the same way). Samples are binned by density; the mean speed per bin is set
beside Weidmann's (1993) fundamental diagram v(ρ) = 1.34 · (1 − exp(−1.913 · (1/ρ − 1/5.4))).
Being per sample, the means weight a frame with one walker in an area like a frame with
ten: that is the usual fundamental-diagram practice, and it reads higher than a mean over
every walker's speed when queues form.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import pedpy
import shapely
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

FRAME_INTERVAL_S = 0.1  # positions every 0.1 s
FRAME_RATE = 1.0 / FRAME_INTERVAL_S
SPEED_FRAME_STEP = 5  # frames before and after: speed over a 1 s window
CUTOFF_RADIUS = 1.5  # m, largest extent of a Voronoi cell
WEIDMANN_FREE_SPEED = 1.34  # m/s
WEIDMANN_GAMMA = 1.913  # 1/m^2
WEIDMANN_JAM_DENSITY = 5.4  # 1/m^2
DENSITY_EDGES: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)  # 1/m^2
SLOW_SPEED = 0.2  # m/s: a walker this slow is standing, not walking
SAMPLE_COLUMNS = ["area", "frame", "density", "speed", "slow"]
MIN_BIN_SAMPLES = 20  # area-frames; fewer and a bin's mean is not judged
TOLERANCE = 0.20  # relative difference to Weidmann allowed
FREE_FLOW_DENSITY = 0.2  # 1/m^2: the first bin is free flow
FREE_FLOW_MIN_SPEED = 1.1  # m/s

# Rectangles (x0, y0, x1, y1) inside aisles of the bazaar map, away from crossings.
BAZAAR_AREAS: dict[str, tuple[float, float, float, float]] = {
    "main aisle west": (3.5, 13.5, 7.5, 16.5),
    "main aisle east": (22.5, 13.5, 27.5, 16.5),
    "aisle x=10 north": (8.5, 17.0, 11.0, 20.5),
    "aisle x=20 south": (18.75, 3.0, 21.25, 6.0),
    "aisle y=8 centre": (12.0, 6.5, 17.5, 9.0),
    "aisle y=22 east": (22.0, 21.0, 28.0, 23.5),
    "aisle x=30": (29.0, 9.5, 31.5, 13.0),
}


def weidmann_speed(density: float | np.ndarray) -> np.ndarray:
    """Weidmann's fundamental diagram: mean walking speed (m/s) at a density (1/m^2)."""
    rho = np.asarray(density, dtype=np.float64)
    with np.errstate(divide="ignore"):
        inverse = np.where(rho > 0, 1.0 / np.maximum(rho, 1e-12), np.inf)
    speed = WEIDMANN_FREE_SPEED * (
        1.0 - np.exp(-WEIDMANN_GAMMA * (inverse - 1 / WEIDMANN_JAM_DENSITY))
    )
    result: np.ndarray = np.maximum(speed, 0.0)
    return result


@dataclass
class TrajectoryRecorder:
    """Collects (id, frame, x, y, walking) rows from world snapshots."""

    rows: list[tuple[int, int, float, float, bool]] = field(default_factory=list)

    def record(self, frame: int, snapshot: Mapping[str, Any]) -> None:
        for p in snapshot["pedestrians"]:
            self.rows.append((int(p["id"]), frame, float(p["x"]), float(p["y"]), not p["dwelling"]))

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows, columns=["id", "frame", "x", "y", "walking"])


def walkable_polygon(
    width: float, height: float, stalls: Iterable[Sequence[Sequence[float]]]
) -> Polygon:
    """The market floor: its outline minus the stalls."""
    floor = box(0.0, 0.0, width, height).difference(unary_union([Polygon(s) for s in stalls]))
    if not isinstance(floor, Polygon):
        raise ValueError("the walkable floor of the map is not one connected polygon")
    return floor


def measurement_areas(
    rects: Mapping[str, tuple[float, float, float, float]], floor: Polygon
) -> dict[str, pedpy.MeasurementArea]:
    """PedPy measurement areas; each must lie on the walkable floor."""
    areas = {}
    for name, (x0, y0, x1, y1) in rects.items():
        rect = box(x0, y0, x1, y1)
        if not floor.buffer(1e-9).contains(rect):
            raise ValueError(f"measurement area {name!r} is not on the walkable floor")
        areas[name] = pedpy.MeasurementArea(rect)
    return areas


def area_samples(
    trajectories: pd.DataFrame,
    floor: Polygon,
    areas: Mapping[str, pedpy.MeasurementArea],
    prune: bool = True,
) -> pd.DataFrame:
    """Per area and frame: Voronoi density (all) and the walking pedestrians' speed.

    ``trajectories`` has columns id, frame, x, y, walking. Frames whose area holds no
    walking pedestrian with a speed are left out, and so are positions off the walkable
    floor (PedPy gives them no cell). ``prune=False`` tessellates everyone
    in every frame (the same figures, slower: see ``near_areas``).
    """
    columns = SAMPLE_COLUMNS
    # A body pressed against a stall may have its centre a hair inside it: off the floor.
    on_floor = shapely.contains_xy(floor, trajectories["x"], trajectories["y"])
    trajectories = trajectories[on_floor]
    if trajectories.empty:
        return pd.DataFrame(columns=columns)
    traj = pedpy.TrajectoryData(
        data=trajectories[["id", "frame", "x", "y"]].copy(), frame_rate=FRAME_RATE
    )
    walkable = pedpy.WalkableArea(floor)
    positions = near_areas(traj.data, areas) if prune else traj.data[["id", "frame", "x", "y"]]
    if positions.empty:
        return pd.DataFrame(columns=columns)
    near = pedpy.TrajectoryData(data=positions.copy(), frame_rate=FRAME_RATE)
    cells = pedpy.compute_individual_voronoi_polygons(
        traj_data=near,
        walkable_area=walkable,
        cut_off=pedpy.Cutoff(radius=CUTOFF_RADIUS, quad_segments=3),
    )
    speed = pedpy.compute_individual_speed(
        traj_data=traj,
        frame_step=SPEED_FRAME_STEP,
        speed_calculation=pedpy.SpeedCalculation.BORDER_EXCLUDE,
    )
    walking = trajectories[["id", "frame", "walking"]]
    parts = []
    for name, area in areas.items():
        density, per_person = pedpy.compute_voronoi_density(
            individual_voronoi_data=cells, measurement_area=area
        )
        speeds = walking_speed(per_person, speed, walking)
        part = density.merge(speeds, on="frame", how="inner")
        part.insert(0, "area", name)
        parts.append(part[columns])
    return pd.concat(parts, ignore_index=True)


def near_areas(positions: pd.DataFrame, areas: Mapping[str, pedpy.MeasurementArea]) -> pd.DataFrame:
    """The rows whose pedestrian can shape a Voronoi cell that reaches a measurement area.

    A cell extends at most ``CUTOFF_RADIUS`` from its pedestrian, and only neighbours
    closer than twice that cut it: pedestrians farther than three radii from every area
    change no cell that counts, and frames with nobody within one radius give no sample.
    Leaving them out gives the same figures for much less geometry.
    """
    union = unary_union([a.polygon for a in areas.values()])
    points = shapely.points(positions["x"].to_numpy(), positions["y"].to_numpy())
    distance = shapely.distance(union, points)
    close = positions[distance <= 3 * CUTOFF_RADIUS]
    frames = positions.loc[distance <= CUTOFF_RADIUS, "frame"].unique()
    return close[close["frame"].isin(frames)][["id", "frame", "x", "y"]].copy()


def walking_speed(
    per_person: pd.DataFrame, speed: pd.DataFrame, walking: pd.DataFrame
) -> pd.DataFrame:
    """Per frame: the walkers' mean speed and the share of them under ``SLOW_SPEED``.

    Each walker is weighted by the area its cell shares with the measurement area.
    """
    df = per_person[["id", "frame", "intersection"]].merge(
        speed[["id", "frame", "speed"]], on=["id", "frame"]
    )
    df = df.merge(walking, on=["id", "frame"])
    df["weight"] = shapely.area(df["intersection"].to_numpy())
    df = df[df["walking"] & (df["weight"] > 0)]
    df = df.assign(
        weighted=df["weight"] * df["speed"],
        slow=df["weight"] * (df["speed"] < SLOW_SPEED),
    )
    sums = df.groupby("frame")[["weighted", "slow", "weight"]].sum()
    return pd.DataFrame(
        {
            "frame": sums.index,
            "speed": (sums["weighted"] / sums["weight"]).to_numpy(),
            "slow": (sums["slow"] / sums["weight"]).to_numpy(),
        }
    )


def speed_density_table(
    samples: pd.DataFrame,
    edges: Sequence[float] = DENSITY_EDGES,
    min_samples: int = MIN_BIN_SAMPLES,
) -> list[dict[str, Any]]:
    """Mean walking speed per density bin beside Weidmann's speed at the bin's mean density."""
    table = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        in_bin = samples[(samples["density"] > lo) & (samples["density"] <= hi)]
        n = len(in_bin)
        row: dict[str, Any] = {"lo": lo, "hi": hi, "samples": n}
        if n:
            rho = float(in_bin["density"].mean())
            v = float(in_bin["speed"].mean())
            w = float(weidmann_speed(rho))
            row.update(
                density=rho,
                speed=v,
                slow_share=float(in_bin["slow"].mean()),
                weidmann=w,
                relative_difference=(v - w) / w,
            )
        row["judged"] = n >= min_samples
        row["ok"] = bin_ok(row) if row["judged"] else None
        table.append(row)
    return table


def bin_ok(row: Mapping[str, Any]) -> bool:
    """Within the tolerance of Weidmann's curve; the free-flow bin also fast enough."""
    ok = abs(row["relative_difference"]) <= TOLERANCE
    if row["lo"] < FREE_FLOW_DENSITY:
        ok = ok and row["speed"] >= FREE_FLOW_MIN_SPEED
    return bool(ok)

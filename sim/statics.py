"""What a world derives from its static map: grids and distance fields, cached per process."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from sim.config import WorldConfig
from sim.flow import cached_flows, distance_fields
from sim.grid import OccupancyGrid
from sim.market import MarketMap

Array = NDArray[np.float64]
CLEARANCE = 0.05  # m added to every inflation so bodies do not graze the walls


@dataclass(frozen=True)
class MarketGrids:
    """Navigation grids of one map: the robot's (inflated by its half-width) and the crowd's."""

    robot: OccupancyGrid
    pedestrian: OccupancyGrid
    target_distance: Array  # (T, W, H) m to each shop (first n_shops) and each gate
    target_flow: NDArray[np.float32]  # (T, W, H, 2) unit direction toward each target
    goal_distance: Array  # (W, H) m to the robot's goal on the robot grid
    n_shops: int

    def goal_distance_at(self, xy: tuple[float, ...]) -> float:
        i, j = self.robot.cell_of(float(xy[0]), float(xy[1]))
        d = float(self.goal_distance[i, j])
        if not np.isfinite(d):
            i, j = self.robot.nearest_free(i, j)
            d = float(self.goal_distance[i, j])
        return d

    def pedestrian_cells(self, pos: Array) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        res = self.pedestrian.resolution
        # minimum/maximum rather than np.clip: this runs every step and clip is slow on ints.
        i = np.minimum(np.maximum((pos[:, 0] / res).astype(np.int64), 0), self.pedestrian.nx - 1)
        j = np.minimum(np.maximum((pos[:, 1] / res).astype(np.int64), 0), self.pedestrian.ny - 1)
        return i, j


def market_grids(market: MarketMap, config: WorldConfig) -> MarketGrids:
    return _market_grids(
        market, config.robot.grid_resolution, config.robot.width / 2, config.crowd.radius
    )


@lru_cache(maxsize=4)
def _market_grids(
    market: MarketMap, resolution: float, robot_half_width: float, ped_radius: float
) -> MarketGrids:
    def grid(inflation: float) -> OccupancyGrid:
        return OccupancyGrid.from_geometry(
            market.width,
            market.height,
            market.walls,
            market.stalls,
            resolution=resolution,
            inflation=inflation + CLEARANCE,
        )

    robot, pedestrian = grid(robot_half_width), grid(ped_radius)
    targets = [*(s.point for s in market.shops), *market.gates]
    cells = tuple(pedestrian.nearest_free(*pedestrian.cell_of(x, y)) for x, y in targets)
    blocked = np.ascontiguousarray(pedestrian.blocked)
    dist, flow = cached_flows(
        (market.name, resolution, ped_radius), blocked.tobytes(), blocked.shape, cells, resolution
    )
    goal_cell = robot.nearest_free(*robot.cell_of(*market.robot_goal))
    goal_dist = distance_fields(np.asarray(robot.blocked), [goal_cell], resolution)[0]
    goal_dist.setflags(write=False)
    return MarketGrids(robot, pedestrian, dist, flow, goal_dist, len(market.shops))

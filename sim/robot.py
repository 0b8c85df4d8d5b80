"""The robot's navigation: D* Lite on the static grid with extra cost near pedestrians."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sim.config import RobotConfig
from sim.dstar_lite import DStarLite
from sim.grid import OccupancyGrid

Array = NDArray[np.float64]


class RobotNavigator:
    """Keeps a D* Lite plan to the goal and repairs it as the crowd moves."""

    def __init__(
        self,
        grid: OccupancyGrid,
        start: tuple[float, float],
        goal: tuple[float, float],
        config: RobotConfig,
    ) -> None:
        self.grid = grid
        self.config = config
        self.goal = np.array(goal, dtype=float)
        start_cell = grid.nearest_free(*grid.cell_of(*start))
        goal_cell = grid.nearest_free(*grid.cell_of(*goal))
        self.planner = DStarLite(grid, start_cell, goal_cell)
        self.planner.compute_shortest_path()
        self.path = self._polyline(np.array(start, dtype=float))
        self._rounded: list[list[float]] = []
        self._rounded_of: Array | None = None
        cx = (np.arange(grid.nx) + 0.5) * grid.resolution
        cy = (np.arange(grid.ny) + 0.5) * grid.resolution
        self._cx, self._cy = np.meshgrid(cx, cy, indexing="ij")

    def crowd_costs(self, ped_pos: Array, dweller_pos: Array | None = None) -> Array:
        """Extra traversal cost of every cell near a pedestrian; dwelling shoppers cost more.

        A shopper standing at a stall is an obstacle for the planner, not a player: the
        cells around it cost ``dweller_cell_cost``, around a walker ``crowd_cell_cost``.
        """
        costs = np.zeros(self.grid.shape)
        dwellers = np.zeros((0, 2)) if dweller_pos is None else dweller_pos
        self._mark(costs, ped_pos, self.config.crowd_cell_cost, self.config.crowd_cell_radius)
        self._mark(costs, dwellers, self.config.dweller_cell_cost, self.config.dweller_cell_radius)
        return costs

    def _mark(self, costs: Array, positions: Array, cost: float, r: float) -> None:
        res = self.grid.resolution
        reach = int(math.ceil(r / res))
        for x, y in positions:
            i0, j0 = int(x / res), int(y / res)
            i_lo, i_hi = max(i0 - reach, 0), min(i0 + reach + 1, self.grid.nx)
            j_lo, j_hi = max(j0 - reach, 0), min(j0 + reach + 1, self.grid.ny)
            if i_lo >= i_hi or j_lo >= j_hi:
                continue
            dx = self._cx[i_lo:i_hi, j_lo:j_hi] - x
            dy = self._cy[i_lo:i_hi, j_lo:j_hi] - y
            window = costs[i_lo:i_hi, j_lo:j_hi]
            window[dx * dx + dy * dy <= r * r] = cost

    def replan(self, robot_pos: Array, ped_pos: Array, dweller_pos: Array | None = None) -> None:
        """Move the start to the robot, update the cells the crowd changed, repair the plan."""
        cell = self.grid.cell_of(float(robot_pos[0]), float(robot_pos[1]))
        cell = self.grid.nearest_free(*cell)
        self.planner.move_start(cell)
        self.planner.update_costs(self.crowd_costs(ped_pos, dweller_pos))
        self.planner.compute_shortest_path()
        self.path = self._polyline(robot_pos)

    def rounded_path(self) -> list[list[float]]:
        """The plan as [x, y] pairs rounded to 0.1 mm, worked out once per plan.

        Frames carry it 20–30 times a second, and the plan changes only when it is
        repaired (every 0.4 s): callers must not modify the list.
        """
        if self._rounded_of is not self.path:
            self._rounded = [[round(float(x), 4), round(float(y), 4)] for x, y in self.path]
            self._rounded_of = self.path
        return self._rounded

    def _polyline(self, robot_pos: Array) -> Array:
        cells = self.planner.path()
        if not cells:
            return np.array([robot_pos, robot_pos])
        if len(cells) < 2:
            return np.array([robot_pos, self.goal])
        centres = (np.array(cells[1:], dtype=np.float64) + 0.5) * self.grid.resolution
        points: Array = np.vstack([robot_pos, centres, self.goal])  # as grid.centre() computes
        return points

    def carrot(self, robot_pos: Array) -> Array:
        """The point ``lookahead`` metres ahead along the plan (the path starts at the robot)."""
        # The carrot lies within the first few cells of the plan (each step is at least a
        # cell long): measure those, the whole plan only if they fall short of the reach.
        reach = self.config.lookahead
        within = int(math.ceil(reach / self.grid.resolution)) + 3
        for points in (self.path[:within], self.path):
            path = np.vstack([robot_pos, points[1:]])
            seg = np.diff(path, axis=0)
            lengths = np.hypot(seg[:, 0], seg[:, 1])
            cum = np.cumsum(lengths)
            k = int(np.searchsorted(cum, reach))
            if k < len(seg) or len(points) == len(self.path):
                break
        if k >= len(seg):
            return path[-1]
        before = cum[k] - lengths[k]
        frac = (reach - before) / max(lengths[k], 1e-9)
        point: Array = path[k] + seg[k] * frac
        return point

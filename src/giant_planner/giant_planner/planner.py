"""The global planner: map in, world-frame path out, or a coded failure. No ROS here.

One :class:`GlobalPlanner` holds the current map's inflated grid and compiled search graph
(built once per map in :meth:`GlobalPlanner.set_map`), and answers :meth:`GlobalPlanner.plan`
queries against it. The node, the simulator's evaluation and the benchmark all call this class,
so what is measured in-process is what the ROS system does.

A query: check start and goal lie on the map; if one is in a blocked cell (an obstacle or the
inflated zone), move it to the nearest free cell within ``snap_tolerance`` (farther is an error,
never a silent move); run A*; turn the cell path into a polyline that starts at the start point
and ends exactly at the goal (at the snapped points when snapping happened); straighten it;
resample it at ``path_spacing``.

The A* cell path of a (start cell, goal cell) pair is remembered per prepared map (a bounded
least-recently-used memo, emptied when the map changes): the search is deterministic on a fixed
grid, so a repeated pair gets the same cells, and everything that depends on the exact start and
goal points runs again. Robots that stay near one place and evaluation episodes that repeat a
scenario's start and goal positions ask for the same pairs.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from giant_planner.astar import GridSearch
from giant_planner.errors import PlanErrorCode, PlanningError
from giant_planner.grid import OccupancyMap, obstacle_mask
from giant_planner.inflation import InflatedGrid, inflate
from giant_planner.params import PlannerParams, load_params
from giant_planner.path import polyline_length, resample_clear, shortcut, turning_points

#: (start cell, goal cell) pairs whose A* cell path is remembered per map (a few MB at most)
SEARCH_MEMO_SIZE = 2048


@dataclass(frozen=True)
class Plan:
    """A successful plan: ``points`` (N, 2) world frame, evenly spaced, last = goal."""

    points: np.ndarray
    length: float                 # m, along ``points``
    cells: np.ndarray             # (K, 2) (row, col) cell path found by A*
    start: tuple[float, float]    # where the path starts (the snapped start if snapped)
    goal: tuple[float, float]     # where the path ends (the snapped goal if snapped)
    start_snapped: bool
    goal_snapped: bool
    planning_time: float          # s, this query (map preparation excluded)


class GlobalPlanner:
    """A* global planner on an occupancy grid (see the module docstring)."""

    def __init__(self, params: PlannerParams | None = None) -> None:
        self.params = params or load_params()
        self._map: OccupancyMap | None = None
        self._grid: InflatedGrid | None = None
        self._search: GridSearch | None = None
        self._map_key: tuple | None = None
        # (start cell, goal cell) -> read-only cell path, or None when there is no path
        self._memo: OrderedDict[tuple[tuple[int, int], tuple[int, int]],
                                np.ndarray | None] = OrderedDict()

    @property
    def has_map(self) -> bool:
        return self._grid is not None

    @property
    def grid(self) -> InflatedGrid:
        """The current inflated planning grid (raises if no map was set)."""
        if self._grid is None:
            raise RuntimeError("GlobalPlanner: no map set (call set_map first)")
        return self._grid

    def set_map(self, occupancy: OccupancyMap) -> bool:
        """Prepare a map (inflation and search graph, cached). Returns False if unchanged."""
        key = (occupancy.spec, occupancy.data.tobytes())
        if key == self._map_key:
            return False
        p = self.params
        obstacles = obstacle_mask(occupancy.data, p.occupied_threshold, p.free_threshold,
                                  p.unknown)
        grid = inflate(occupancy.spec, obstacles, p.inflation_radius,
                       outside_is_obstacle=p.unknown == "obstacle",
                       cost_scaling_distance=p.cost_scaling_distance, cost_weight=p.cost_weight)
        self._search = GridSearch(grid)
        self._grid, self._map, self._map_key = grid, occupancy, key
        self._memo.clear()
        return True

    def clear_map(self) -> None:
        """Forget the map (it was withdrawn): ``plan`` fails until the next ``set_map``."""
        self._map = self._grid = self._search = self._map_key = None
        self._memo.clear()

    def plan(self, start: tuple[float, float], goal: tuple[float, float]) -> Plan:
        """Plan from world point ``start`` to ``goal``; raises :class:`PlanningError`."""
        t0 = time.perf_counter()
        grid, search, p = self.grid, self._search, self.params
        assert search is not None
        s_uv, s_cell, s_snapped = self._endpoint(start, "start")
        g_uv, g_cell, g_snapped = self._endpoint(goal, "goal")

        cells = self._cells(search, s_cell, g_cell)
        if cells is None:
            raise PlanningError(
                PlanErrorCode.NO_VALID_PATH,
                f"no path from start {_pt(start)} (cell {s_cell}) to goal {_pt(goal)} (cell "
                f"{g_cell}): every route crosses an obstacle or the inflated zone "
                f"(inflation radius {p.inflation_radius:.3f} m)")

        centres = np.column_stack([cells[:, 1] + 0.5, cells[:, 0] + 0.5])
        poly = turning_points(np.vstack([s_uv, centres, g_uv]))
        if p.shortcut:
            poly = shortcut(grid, poly)
        spacing_cells = p.path_spacing / grid.spec.resolution
        points = grid.spec.to_world(resample_clear(grid, poly, spacing_cells))
        # exact end points (grid units round-trip to within 1 ulp; callers compare to the goal)
        if not s_snapped:
            points[0] = (float(start[0]), float(start[1]))
        if not g_snapped:
            points[-1] = (float(goal[0]), float(goal[1]))

        elapsed = time.perf_counter() - t0
        if p.max_planning_time > 0.0 and elapsed > p.max_planning_time:
            # The compiled search cannot be interrupted; a plan that took longer than the
            # budget is reported, not used, so a caller learns its rate cannot be met.
            raise PlanningError(
                PlanErrorCode.TIMEOUT,
                f"planning from cell {s_cell} to cell {g_cell} took {elapsed * 1e3:.1f} ms, "
                f"more than search.max_planning_time = {p.max_planning_time * 1e3:.1f} ms")
        sw, gw = points[0], points[-1]
        return Plan(points, polyline_length(points), cells.copy(), (float(sw[0]), float(sw[1])),
                    (float(gw[0]), float(gw[1])), s_snapped, g_snapped, elapsed)

    def _cells(self, search: GridSearch, s_cell: tuple[int, int], g_cell: tuple[int, int]
               ) -> np.ndarray | None:
        """A*'s cell path from ``s_cell`` to ``g_cell`` (None: no path), through the memo."""
        key = (s_cell, g_cell)
        memo = self._memo
        if key in memo:
            memo.move_to_end(key)
            return memo[key]
        cells = search.search(s_cell, g_cell)
        if cells is not None:
            cells.setflags(write=False)
        memo[key] = cells
        if len(memo) > SEARCH_MEMO_SIZE:
            memo.popitem(last=False)
        return cells

    def _endpoint(self, xy: tuple[float, float], which: str
                  ) -> tuple[np.ndarray, tuple[int, int], bool]:
        """Validate and, if needed, snap an endpoint: (grid units point, cell, snapped)."""
        grid, p = self.grid, self.params
        spec = grid.spec
        up = which.upper()
        x, y = float(xy[0]), float(xy[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise PlanningError(PlanErrorCode[f"{up}_OUTSIDE_MAP"],
                                f"{which} {_pt((x, y))} is not a finite point")
        row, col = spec.cell_of(x, y)
        if not spec.contains(row, col):
            x1 = spec.origin_x + spec.width * spec.resolution
            y1 = spec.origin_y + spec.height * spec.resolution
            raise PlanningError(
                PlanErrorCode[f"{up}_OUTSIDE_MAP"],
                f"{which} {_pt((x, y))} is outside the map: cell ({row}, {col}) not in rows "
                f"0..{spec.height - 1}, cols 0..{spec.width - 1} (the map covers x in "
                f"[{spec.origin_x:.2f}, {x1:.2f}], y in [{spec.origin_y:.2f}, {y1:.2f}] m)")
        uv = spec.to_grid(np.array([x, y]))
        if not grid.blocked[row, col]:
            return uv, (row, col), False
        snapped = snap_to_free(grid, uv, p.snap_tolerance)
        if snapped is None:
            raise PlanningError(
                PlanErrorCode[f"{up}_OCCUPIED"],
                f"{which} {_pt((x, y))} cell ({row}, {col}) {grid.blocked_reason(row, col)}, "
                f"and no free cell lies within search.snap_tolerance = {p.snap_tolerance} m")
        r, c = snapped
        return np.array([c + 0.5, r + 0.5]), snapped, True


def snap_to_free(grid: InflatedGrid, uv: np.ndarray, tolerance: float) -> tuple[int, int] | None:
    """The free cell whose centre is nearest to ``uv`` (grid units), within ``tolerance`` m."""
    res = grid.spec.resolution
    k = int(math.floor(tolerance / res)) + 1
    H, W = grid.shape
    c0, r0 = int(math.floor(uv[0])), int(math.floor(uv[1]))
    rs, re = max(0, r0 - k), min(H, r0 + k + 1)
    cs, ce = max(0, c0 - k), min(W, c0 + k + 1)
    free = ~grid.blocked[rs:re, cs:ce]
    if not free.any():
        return None
    rr, cc = np.nonzero(free)
    d = np.hypot(cc + cs + 0.5 - uv[0], rr + rs + 0.5 - uv[1]) * res
    i = int(np.argmin(d))
    if d[i] > tolerance:
        return None
    return int(rr[i] + rs), int(cc[i] + cs)


def _pt(xy: tuple[float, float]) -> str:
    return f"({xy[0]:.3f}, {xy[1]:.3f}) m"

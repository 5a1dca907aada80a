"""8-connected A* on the inflated grid, run by a compiled library, optimal and corner-safe.

Why tcod: of the compiled 8-connected routes compared against scipy's Dijkstra on the same
graph (pyastar2d, skimage's MCP_Geometric, scipy csgraph, tcod), only ``tcod.path`` is both
optimal (octile costs, equal to the reference) and corner-safe, and it is among the fastest
(comparison table and timings: README, "Planner"). It is python-tcod, the maintained official
binding of libtcod (BSD-2, C core through cffi; pinned in requirements.txt).

tcod's path module is a general graph A*: we give it the 8 move directions as edge rules, the
no-corner-cutting rule as a per-direction *condition* array (a diagonal move from a cell exists
only if both orthogonal neighbours it passes are free), the cell costs, and the octile
heuristic, which is admissible and consistent for these moves, so its path cost equals
Dijkstra's. Our wrapper adds inflation, snapping, failure codes and the path post-processing
around it; the graph and one reusable Pathfinder are built once per map.

tcod works in integer costs: an orthogonal step costs ``CARD`` units, a diagonal ``DIAG``, with
``DIAG / CARD`` a continued-fraction convergent of sqrt(2) (3363/2378 is sqrt(2) to 4e-8). Its
distances are int32, so the largest pair is chosen for which no path on this grid can
overflow; large grids with a strong gradient use a coarser one (12/17 at worst, 2e-3 off).
"""

from __future__ import annotations

import numpy as np
import tcod.path

from giant_planner.inflation import InflatedGrid

#: (orthogonal, diagonal) step costs, best approximation of sqrt(2) first
SQRT2_UNITS = ((2378, 3363), (985, 1393), (408, 577), (169, 239), (70, 99), (29, 41), (12, 17))
INT32_MAX = 2**31 - 1
DIAGONALS = ((-1, -1), (-1, 1), (1, -1), (1, 1))
ORTHOGONALS = ((-1, 0), (1, 0), (0, -1), (0, 1))


def step_units(free_cells: int, max_cost: int, height: int, width: int) -> tuple[int, int]:
    """The finest (CARD, DIAG) for which no distance nor A* priority can overflow int32.

    A shortest path visits a cell at most once, so its cost is below
    ``free_cells * DIAG * max_cost``; the heuristic adds at most ``(height + width) * DIAG``
    times the base cost.
    """
    for card, diag in SQRT2_UNITS:
        if (free_cells + height + width) * diag * max(max_cost, 1) < INT32_MAX:
            return card, diag
    raise ValueError(f"grid too large for int32 path costs: {free_cells} free cells with cell "
                     f"cost up to {max_cost}; lower inflation.cost_weight")


def corner_safe_diagonals(free: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """For each diagonal (dr, dc): cells from which that move passes no blocked corner cell.

    Moving from (r, c) to (r+dr, c+dc) sweeps past (r+dr, c) and (r, c+dc); both must be free.
    """
    H, W = free.shape
    out = {}
    for dr, dc in DIAGONALS:
        ok = np.zeros((H, W), dtype=bool)
        r0, r1 = max(0, -dr), H - max(0, dr)
        c0, c1 = max(0, -dc), W - max(0, dc)
        ok[r0:r1, c0:c1] = free[r0 + dr:r1 + dr, c0:c1] & free[r0:r1, c0 + dc:c1 + dc]
        out[(dr, dc)] = ok
    return out


class GridSearch:
    """Compiled A* over one :class:`InflatedGrid`; build once per map, query many times."""

    def __init__(self, grid: InflatedGrid) -> None:
        self.grid = grid
        H, W = grid.shape
        cost = np.ascontiguousarray(grid.cost)
        free = cost > 0
        self.card, self.diag = step_units(int(free.sum()), int(cost.max()), H, W)
        self._keep = [cost]  # tcod keeps raw pointers into these arrays
        graph = tcod.path.CustomGraph((H, W))
        for d in ORTHOGONALS:
            graph.add_edge(d, self.card, cost=cost)
        for d, ok in corner_safe_diagonals(free).items():
            self._keep.append(ok)
            graph.add_edge(d, self.diag, cost=cost, condition=ok)
        base = grid.base_cost
        graph.set_heuristic(cardinal=self.card * base, diagonal=self.diag * base)
        self._graph = graph
        # One Pathfinder per map, reset between queries: a fresh one allocates and fills three
        # grid-sized arrays (0.4 ms at 300 x 300, 4.5 ms at 1000 x 1000, measured).
        self._pf = tcod.path.Pathfinder(graph)
        self._unreached = np.iinfo(self._pf.distance.dtype).max

    def search(self, start: tuple[int, int], goal: tuple[int, int]) -> np.ndarray | None:
        """Cells (K, 2) (row, col) of a cheapest path from ``start`` to ``goal``, or None.

        Both cells must be free (the caller snaps them); the path includes both ends.
        """
        pf = self._pf
        # Documented reset: edit ``distance`` then ``rebuild_frontier``. Stale parent pointers
        # of the previous query only matter for cells left unreached, hence the check below.
        pf.distance[...] = self._unreached
        pf.rebuild_frontier()
        pf.add_root(start)
        path = pf.path_to(goal)
        if pf.distance[goal] == self._unreached or len(path) == 0 \
                or tuple(path[0]) != tuple(start) or tuple(path[-1]) != tuple(goal):
            return None
        return np.asarray(path, dtype=np.int64)

    def path_cost(self, cells: np.ndarray) -> float:
        """Cost of a cell path in the search's own metric, in orthogonal steps of base cost.

        Entering a cell costs ``step_length * cost[cell] / base_cost`` (1 or sqrt(2) per step
        away from obstacles, as in the reference graph).
        """
        steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
        length = np.where(steps == 2, np.sqrt(2.0), 1.0)
        return float(np.sum(length * self.grid.cost[cells[1:, 0], cells[1:, 1]])
                     / self.grid.base_cost)

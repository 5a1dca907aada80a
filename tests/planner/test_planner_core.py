"""Global planner core (giant_planner, no ROS): optimality, safety, failures, path shape.

The search is checked against an independent reference, scipy.sparse.csgraph.dijkstra on the
same 8-connected graph (orthogonal step 1, diagonal sqrt(2), entering a cell multiplies by its
cost, no diagonal step past a blocked cell), built here from the blocked/cost arrays.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from giant_planner.astar import GridSearch
from giant_planner.errors import PlanErrorCode, PlanningError
from giant_planner.grid import GridSpec, OccupancyMap, obstacle_mask
from giant_planner.inflation import inflate, segments_clear
from giant_planner.params import load_params
from giant_planner.planner import GlobalPlanner
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

SQ2 = math.sqrt(2.0)
MOVES = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]


def reference_graph(blocked: np.ndarray, cost: np.ndarray | None = None):
    """CSR graph of free cells: edge (a -> b) = step length * cost[b], corner-safe diagonals."""
    H, W = blocked.shape
    free = ~blocked
    cost = np.ones((H, W)) if cost is None else cost.astype(float)
    idx = np.arange(H * W).reshape(H, W)
    rows, cols, w = [], [], []
    for dr, dc in MOVES:
        for r in range(H):
            for c in range(W):
                r2, c2 = r + dr, c + dc
                if not (0 <= r2 < H and 0 <= c2 < W) or not (free[r, c] and free[r2, c2]):
                    continue
                if dr and dc and not (free[r + dr, c] and free[r, c + dc]):
                    continue
                rows.append(idx[r, c])
                cols.append(idx[r2, c2])
                w.append((SQ2 if dr and dc else 1.0) * cost[r2, c2])
    return coo_matrix((w, (rows, cols)), shape=(H * W, H * W)).tocsr()


def random_obstacles(rng: np.random.Generator, H: int, W: int, density: float) -> np.ndarray:
    """Random blobs and single cells: many narrow gaps and diagonal corners."""
    b = rng.random((H, W)) < density
    for _ in range(3):
        r, c = rng.integers(0, H), rng.integers(0, W)
        b[max(0, r - 3):r + 3, max(0, c - 1):c + 1] = True
    return b


def make_map(blocked_or_data: np.ndarray, res: float = 0.1, origin=(0.0, 0.0)) -> OccupancyMap:
    a = np.asarray(blocked_or_data)
    data = (a * 100).astype(np.int8) if a.dtype == bool else a.astype(np.int8)
    H, W = data.shape
    return OccupancyMap.from_flat(data.ravel(), W, H, res, *origin)


#: planner.yaml keeps paths off walls with a cost gradient; the optimality tests compare
#: against plain shortest-path references, so they turn it off unless a test asks for it.
PLAIN = {"cost_scaling_distance": 0.0, "cost_weight": 0.0}


def planner(**changes) -> GlobalPlanner:
    return GlobalPlanner(dataclasses.replace(load_params(), **{**PLAIN, **changes}))


def dense_points(points: np.ndarray, step: float) -> np.ndarray:
    """Samples every <= ``step`` along a world polyline."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
        out.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
    return np.vstack(out)


def free_cells_hit(grid, points: np.ndarray, step: float) -> np.ndarray:
    """Cells visited by a dense sampling of a world polyline (independent of segments_clear)."""
    uv = grid.spec.to_grid(dense_points(points, step))
    return np.floor(uv[:, ::-1]).astype(int)


# ------------------------------------------------------------------------------- optimality
@pytest.mark.parametrize("gradient", [False, True])
def test_astar_cost_equals_dijkstra_on_random_grids(gradient):
    rng = np.random.default_rng(7 if gradient else 3)
    checked = unreachable = 0
    for _ in range(8):
        H, W = rng.integers(20, 36, 2)
        obstacles = random_obstacles(rng, H, W, 0.25)
        spec = GridSpec(int(W), int(H), 0.1, 0.0, 0.0)
        grid = inflate(spec, obstacles, 0.0, outside_is_obstacle=False,
                       cost_scaling_distance=0.3 if gradient else 0.0,
                       cost_weight=2.0 if gradient else 0.0)
        assert np.array_equal(grid.blocked, obstacles)
        if gradient:
            assert len(np.unique(grid.cost[~grid.blocked])) > 2
        search = GridSearch(grid)
        G = reference_graph(grid.blocked, grid.cost / grid.base_cost)
        free = np.argwhere(~grid.blocked)
        for s, g in free[rng.integers(0, len(free), (6, 2))]:
            ref = dijkstra(G, indices=s[0] * W + s[1])[g[0] * W + g[1]]
            cells = search.search(tuple(s), tuple(g))
            if not np.isfinite(ref):
                assert cells is None
                unreachable += 1
                continue
            assert cells is not None
            steps = np.abs(np.diff(cells, axis=0))
            assert steps.max() <= 1 and (steps.sum(axis=1) >= 1).all()
            assert not grid.blocked[cells[:, 0], cells[:, 1]].any()
            # diagonal steps never pass a blocked corner cell
            for a, b in zip(cells[:-1], cells[1:], strict=True):
                if a[0] != b[0] and a[1] != b[1]:
                    assert not grid.blocked[a[0], b[1]] and not grid.blocked[b[0], a[1]]
            assert search.path_cost(cells) == pytest.approx(ref, rel=1e-6, abs=1e-9)
            checked += 1
    assert checked >= 30 and unreachable >= 1


def test_no_corner_cutting_between_diagonal_obstacles():
    # free (0,0) and (1,1) touch only at a corner shared with two obstacle cells
    blocked = np.array([[False, True], [True, False]])
    pl = planner(robot_radius=1e-6, safety_margin=0.0, unknown="free", snap_tolerance=0.0)
    pl.set_map(make_map(blocked))
    with pytest.raises(PlanningError) as e:
        pl.plan((0.05, 0.05), (0.15, 0.15))
    assert e.value.code == PlanErrorCode.NO_VALID_PATH


# ------------------------------------------------------------------------------ inflation
def test_inflation_matches_brute_force_distances():
    rng = np.random.default_rng(1)
    obstacles = rng.random((25, 30)) < 0.04
    spec = GridSpec(30, 25, 0.05, -1.0, 2.0)
    radius = 0.17
    grid = inflate(spec, obstacles, radius, outside_is_obstacle=False)
    occ = np.argwhere(obstacles)
    rr, cc = np.mgrid[:25, :30]
    d = np.min(np.hypot(rr[..., None] - occ[:, 0], cc[..., None] - occ[:, 1]), axis=-1)
    expected = obstacles | ((d - 0.5) * spec.resolution < radius)
    assert np.array_equal(grid.blocked, expected)
    # the map edge counts as an obstacle under the default (unknown = obstacle) policy
    edge = inflate(spec, np.zeros_like(obstacles), radius, outside_is_obstacle=True)
    k = math.ceil(radius / spec.resolution + 0.5) - 1   # cells within radius + half a cell
    assert edge.blocked[:, :k].all() and not edge.blocked[k:-k, k:-k].any()


def test_plans_keep_clear_of_inflated_cells_and_walls():
    rng = np.random.default_rng(5)
    data = np.zeros((80, 80), dtype=np.int8)
    for _ in range(12):
        r, c, s = rng.integers(5, 75), rng.integers(5, 75), rng.integers(2, 6)
        data[r - s:r + s, c - s:c + s] = 100
    pl = planner()
    pl.set_map(make_map(data, res=0.05))
    grid = pl.grid
    free = np.argwhere(~grid.blocked)
    planned = 0
    for s, g in free[rng.integers(0, len(free), (25, 2))]:
        start, goal = grid.spec.cell_centres(np.array([s, g]))
        try:
            plan = pl.plan(tuple(start), tuple(goal))
        except PlanningError as e:
            assert e.code == PlanErrorCode.NO_VALID_PATH
            continue
        planned += 1
        hit = free_cells_hit(grid, plan.points, grid.spec.resolution / 20)
        assert not grid.blocked[hit[:, 0], hit[:, 1]].any()
        # body clearance: every path sample is at least the inflation radius, less one cell
        # (a point may sit anywhere in its free cell), from every obstacle cell's square
        res = grid.spec.resolution
        occ = grid.spec.cell_centres(np.argwhere(grid.obstacles))
        samples = dense_points(plan.points, res / 20)
        dxy = np.maximum(np.abs(samples[:, None, :] - occ[None]) - res / 2, 0.0)
        gap = np.hypot(dxy[..., 0], dxy[..., 1]).min()
        assert gap >= pl.params.inflation_radius - res > pl.params.robot_radius
        # straightening never lengthens the cell path
        cells_len = np.sum(np.hypot(*np.diff(grid.spec.cell_centres(plan.cells), axis=0).T))
        assert plan.length <= cells_len + 1e-9
    assert planned >= 10


def test_segments_clear_agrees_with_dense_sampling():
    rng = np.random.default_rng(11)
    obstacles = rng.random((30, 30)) < 0.05
    grid = inflate(GridSpec(30, 30, 1.0, 0.0, 0.0), obstacles, 0.0, outside_is_obstacle=False)
    a = rng.uniform(0.01, 29.99, (400, 2))
    b = rng.uniform(0.01, 29.99, (400, 2))
    clear = segments_clear(grid, a, b)
    for i in range(len(a)):
        t = np.linspace(0, 1, 6000)[:, None]
        pts = a[i] + t * (b[i] - a[i])
        sampled_hit = grid.blocked[np.floor(pts[:, 1]).astype(int),
                                   np.floor(pts[:, 0]).astype(int)].any()
        if sampled_hit:           # exact check must see every cell the samples see
            assert not clear[i]
    assert clear.any() and not clear.all()
    # a diagonal between two free cells sharing a corner with an obstacle is not clear
    g2 = inflate(GridSpec(2, 2, 1.0, 0.0, 0.0), np.array([[False, True], [False, False]]), 0.0,
                 outside_is_obstacle=False)
    assert not segments_clear(g2, np.array([[0.5, 0.5]]), np.array([[1.5, 1.5]]))[0]
    assert segments_clear(g2, np.array([[0.5, 0.5]]), np.array([[0.5, 1.5]]))[0]


# -------------------------------------------------------------------------- failure codes
def walled_map() -> OccupancyMap:
    """4 x 4 m at 0.1 m: a block at bottom left, a full-height wall at x = 3 m."""
    data = np.zeros((40, 40), dtype=np.int8)
    data[0:15, 0:15] = 100
    data[:, 30] = 100
    return make_map(data)


@pytest.mark.parametrize(("start", "goal", "code", "words"), [
    ((-0.5, 1.0), (2.0, 2.0), PlanErrorCode.START_OUTSIDE_MAP, "outside the map"),
    ((2.0, 2.0), (2.0, 4.2), PlanErrorCode.GOAL_OUTSIDE_MAP, "outside the map"),
    ((0.5, 0.5), (2.0, 2.0), PlanErrorCode.START_OCCUPIED, "is an obstacle"),
    ((2.0, 2.0), (0.5, 0.5), PlanErrorCode.GOAL_OCCUPIED, "is an obstacle"),
    ((2.0, 2.0), (3.5, 2.0), PlanErrorCode.NO_VALID_PATH, "no path"),
    ((float("nan"), 1.0), (2.0, 2.0), PlanErrorCode.START_OUTSIDE_MAP, "not a finite"),
])
def test_failure_codes_on_crafted_map(start, goal, code, words):
    pl = planner(unknown="free")
    pl.set_map(walled_map())
    with pytest.raises(PlanningError) as e:
        pl.plan(start, goal)
    assert e.value.code == code
    assert words in str(e.value) and code.name in str(e.value)
    if code in (PlanErrorCode.START_OCCUPIED, PlanErrorCode.GOAL_OCCUPIED):
        assert "cell (5, 5)" in str(e.value) and "snap_tolerance" in str(e.value)


def test_inflated_start_reports_clearance_and_timeout_code():
    pl = planner(unknown="free", snap_tolerance=0.0)
    pl.set_map(walled_map())
    with pytest.raises(PlanningError) as e:
        pl.plan((1.6, 1.0), (2.0, 2.0))      # 0.1 m from the block: inside the 0.3 m zone
    assert e.value.code == PlanErrorCode.START_OCCUPIED and "inflated zone" in str(e.value)
    slow = planner(unknown="free", max_planning_time=1e-9)
    slow.set_map(walled_map())
    with pytest.raises(PlanningError) as e:
        slow.plan((2.0, 2.0), (2.5, 3.5))
    assert e.value.code == PlanErrorCode.TIMEOUT and "max_planning_time" in str(e.value)


# ------------------------------------------------------------------------- unknown policy
def test_unknown_cells_follow_policy():
    data = np.zeros((30, 60), dtype=np.int8)
    data[:, 28:32] = -1                        # an unknown band across the map
    data[:3, 28:32] = 50                       # between the thresholds: unknown as well
    mask = obstacle_mask(data, 65, 25, "obstacle")
    assert mask[:, 28:32].all() and not mask[:, :28].any()
    assert not obstacle_mask(data, 65, 25, "free").any()
    start, goal = (0.8, 1.5), (5.2, 1.5)
    cautious = planner(unknown="obstacle")
    cautious.set_map(make_map(data))
    with pytest.raises(PlanningError) as e:
        cautious.plan(start, goal)
    assert e.value.code == PlanErrorCode.NO_VALID_PATH
    optimistic = planner(unknown="free")
    optimistic.set_map(make_map(data))
    plan = optimistic.plan(start, goal)
    assert plan.length == pytest.approx(4.4, abs=1e-9)   # straight through the band
    with pytest.raises(ValueError, match="accepted values"):
        obstacle_mask(data, 65, 25, "maybe")


# -------------------------------------------------------------------------------- snapping
def test_snapping_moves_to_nearest_free_cell_within_tolerance():
    pl = planner(unknown="free", snap_tolerance=0.3)
    pl.set_map(walled_map())
    grid = pl.grid
    start = (1.6, 1.0)                         # in the inflated zone next to the block
    plan = pl.plan(start, (2.5, 3.5))
    assert plan.start_snapped and not plan.goal_snapped
    # brute force: nearest free cell centre to the requested start
    centres = grid.spec.cell_centres(np.argwhere(~grid.blocked))
    d = np.hypot(*(centres - start).T)
    assert np.hypot(*(np.array(plan.start) - start)) == pytest.approx(d.min(), abs=1e-12)
    assert np.allclose(plan.points[0], plan.start) and d.min() <= 0.3
    # the same start with a tighter tolerance is an error, not a silent move
    tight = planner(unknown="free", snap_tolerance=0.1)
    tight.set_map(walled_map())
    with pytest.raises(PlanningError) as e:
        tight.plan(start, (2.5, 3.5))
    assert e.value.code == PlanErrorCode.START_OCCUPIED


# -------------------------------------------------------------------------- path geometry
@pytest.mark.parametrize("shortcut", [True, False])
def test_resampled_spacing_and_exact_goal(shortcut):
    pl = planner(unknown="free", shortcut=shortcut, path_spacing=0.3)
    pl.set_map(walled_map())
    goal = (2.437, 3.61)
    plan = pl.plan((1.93, 1.71), goal)
    pts = plan.points
    assert tuple(pts[-1]) == goal and tuple(pts[0]) == (1.93, 1.71)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    # interior gaps are the spacing along the path (chords are shorter only at corners)
    assert np.all(gaps[:-1] <= 0.3 + 1e-9) and 0.0 < gaps[-1] <= 0.3 + 1e-9
    assert np.median(gaps[:-1]) == pytest.approx(0.3, abs=1e-9)
    assert plan.length == pytest.approx(gaps.sum())


def test_config_spacing_gives_paper_lookahead():
    params = load_params()
    from giant_planner.params import config_dir, ros_parameters
    horizon = ros_parameters(config_dir() / "robot.yaml", "/**")["episode"]["path_horizon"]
    assert 1.4 <= params.path_spacing * horizon <= 2.0   # paper's code: ~1.5-2 m ahead


@pytest.mark.parametrize("shortcut", [False, True])
def test_cost_gradient_prefers_middle_of_corridor(shortcut):
    data = np.zeros((16, 60), dtype=np.int8)            # 6 m x 1.6 m corridor at 0.1 m
    data[0, :] = data[-1, :] = 100
    start, goal = (0.5, 0.45), (5.5, 0.45)              # both near the bottom wall
    plain = planner(unknown="free", shortcut=shortcut)
    plain.set_map(make_map(data))
    ys = plain.plan(start, goal).points[:, 1]
    assert np.abs(ys - 0.45).max() < 0.06               # straight along the wall
    middle = planner(unknown="free", shortcut=shortcut, cost_scaling_distance=0.5,
                     cost_weight=3.0)
    middle.set_map(make_map(data))
    ys = middle.plan(start, goal).points[:, 1]
    assert np.median(ys) > 0.7                          # centre line is y = 0.8

"""``giant_bench planner``: the timed plans are real plans, and its plain-cost reference
(``inflation.cost_weight = 0``) plans shortest paths, the paths the passage-centring cost
trades for time."""

import dataclasses

import numpy as np
from giant_bringup.bench import planner as bench
from giant_planner.grid import OccupancyMap
from giant_planner.params import load_params
from giant_planner.planner import GlobalPlanner
from giant_sim.occupancy import occupancy_grid
from giant_sim.scenarios import load_scenario

RES = 0.1


def _cell_length(cells: np.ndarray) -> float:
    """Length of an 8-connected cell path in cells (1 per straight step, sqrt 2 diagonal)."""
    return float(np.linalg.norm(np.diff(cells, axis=0), axis=1).sum())


def test_bench_grid_times_real_plans():
    geometry = load_scenario("random_eval", seed=0).geometry
    plain_params = dataclasses.replace(load_params(), cost_weight=0.0)
    costed = bench.bench_grid(geometry, RES, pairs=12)
    plain = bench.bench_grid(geometry, RES, pairs=12, params=plain_params)
    assert costed["cells"] == plain["cells"] == "150x150"
    assert costed["failures"] == plain["failures"] == 0
    for r in (costed, plain):
        assert 0 < r["median_ms"] <= r["p95_ms"] <= r["max_ms"]
        assert 1.0 < r["mean_path_m"] < 30.0


def test_plain_reference_plans_shortest_cell_paths():
    """Independent reference: with every cell costing its length, A*'s cell path is a
    shortest 8-connected path, so no costed plan between the same cells is shorter."""
    geometry = load_scenario("random_eval", seed=0).geometry
    gm = occupancy_grid(geometry, resolution=RES)
    H, W = gm.data.shape
    occ = OccupancyMap.from_flat(gm.data.ravel(), W, H, RES, *gm.origin)
    costed, plain = GlobalPlanner(), GlobalPlanner(dataclasses.replace(load_params(),
                                                                       cost_weight=0.0))
    costed.set_map(occ)
    plain.set_map(occ)
    rng = np.random.default_rng(1)
    free = np.argwhere(~plain.grid.blocked)
    longer = 0
    for _ in range(10):
        (r0, c0), (r1, c1) = free[rng.integers(0, len(free), 2)]
        s, g = occ.spec.to_world(np.array([[c0 + 0.5, r0 + 0.5], [c1 + 0.5, r1 + 0.5]]))
        a, b = costed.plan(tuple(s), tuple(g)), plain.plan(tuple(s), tuple(g))
        assert _cell_length(b.cells) <= _cell_length(a.cells) + 1e-9
        longer += _cell_length(b.cells) < _cell_length(a.cells) - 1e-9
    assert longer > 0          # the centring cost does change some paths

"""``giant_bench planner``: planning time of the global planner, end to end, in-process.

The map is the 15 m random evaluation scenario rasterised at 0.05 m (300 x 300 cells, the size
the simulator publishes) and the same geometry at 0.015 m (1000 x 1000). For each, the map is
prepared once (inflation and search graph, as planner_node caches them per map), then 100
start/goal pairs drawn uniformly from the free cells are planned, and each call of
``GlobalPlanner.plan`` (snapping, A*, straightening, resampling) is timed. The target at
300 x 300 is median <= 2 ms and p95 <= 5 ms.

At 300 x 300 the same pairs are also planned with ``inflation.cost_weight = 0`` (plain
shortest paths, ``*_300_plain``): the cost that keeps paths in the middle of passages makes
cells cost more than their length, so A*'s straight-line heuristic, still admissible, is
looser and the search expands more cells. The pair shows what that choice costs in time.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from giant_planner.grid import OccupancyMap
from giant_planner.params import PlannerParams, load_params
from giant_planner.planner import GlobalPlanner
from giant_sim.occupancy import occupancy_grid
from giant_sim.scenarios import load_scenario

PAIRS = 100
SEED = 0
GRIDS = ((0.05, "300"), (0.015, "1000"))   # resolution (m) -> key suffix (cells per side)


def bench_grid(geometry, resolution: float, pairs: int = PAIRS, seed: int = SEED,
               params: PlannerParams | None = None) -> dict:
    """Time ``pairs`` random plans on ``geometry`` rasterised at ``resolution`` (the planner's
    configured parameters unless ``params``)."""
    gm = occupancy_grid(geometry, resolution=resolution)
    H, W = gm.data.shape
    occ = OccupancyMap.from_flat(gm.data.ravel(), W, H, resolution, *gm.origin)
    planner = GlobalPlanner(params)
    t0 = time.perf_counter()
    planner.set_map(occ)
    prep = time.perf_counter() - t0

    rng = np.random.default_rng(seed)
    free = np.argwhere(~planner.grid.blocked)
    pick = free[rng.integers(0, len(free), (pairs + 1, 2))]
    pts = occ.spec.to_world(np.stack([pick[..., 1] + rng.random(pick.shape[:2]),
                                      pick[..., 0] + rng.random(pick.shape[:2])], axis=-1))
    planner.plan(tuple(pts[0, 0]), tuple(pts[0, 1]))   # warm-up (first-call imports, caches)
    times, lengths, failures = [], [], 0
    for s, g in pts[1:]:
        t = time.perf_counter()
        try:
            plan = planner.plan(tuple(s), tuple(g))
            lengths.append(plan.length)
        except Exception:   # noqa: BLE001 - counted and reported, the benchmark goes on
            failures += 1
        times.append(time.perf_counter() - t)
    ms = np.array(times) * 1e3
    return {"cells": f"{H}x{W}", "median_ms": float(np.median(ms)),
            "p95_ms": float(np.percentile(ms, 95)), "max_ms": float(ms.max()),
            "map_prep_ms": prep * 1e3, "failures": failures,
            "mean_path_m": float(np.mean(lengths)) if lengths else float("nan")}


def run() -> dict:
    """The section's result: ``{"planner": {"median_ms_300": .., "p95_ms_300": .., ...}}``."""
    scenario = load_scenario("random_eval", seed=SEED)
    out: dict = {"map": "random_eval", "pairs": PAIRS}
    for resolution, key in GRIDS:
        r = bench_grid(scenario.geometry, resolution)
        for name in ("median_ms", "p95_ms", "max_ms", "map_prep_ms", "failures", "mean_path_m"):
            out[f"{name}_{key}"] = round(r[name], 3) if isinstance(r[name], float) else r[name]
        out[f"cells_{key}"] = r["cells"]
    params = load_params()
    plain = bench_grid(scenario.geometry, GRIDS[0][0],
                       params=dataclasses.replace(params, cost_weight=0.0))
    for name in ("median_ms", "p95_ms", "mean_path_m"):
        out[f"{name}_{GRIDS[0][1]}_plain"] = round(plain[name], 3)
    out["cost_weight"] = params.cost_weight
    out["target_met"] = out["median_ms_300"] <= 2.0 and out["p95_ms_300"] <= 5.0
    return {"planner": out}


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))

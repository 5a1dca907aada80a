"""``giant_bench eval``: wall time of evaluation episodes and an ESTIMATE of the full table.

``episode_s_circle40``: one 40-robot ``circle_eval`` episode (seed 0, the method's default
neighbour source, the paper's noise) per method of ``giant_eval --table`` and of the
ablation, run one after the other in this process -- the target is <= 60 s each. An episode
lasts until every robot arrived or collided or the 120 s limit; a policy whose robots get
stuck pays the full 1200 steps (``episode_steps_circle40`` says how many were run).

``*_cpu_s_*``: the same episodes' CPU time -- with the training runs competing for the
cores, the better guess of the wall time on a quiet machine (``load_1min`` says how loaded
this one was).

``stand_still_s_circle40_tracker``: the same episode with every robot standing still for
the whole 120 s, neighbours from the 40 LiDAR trackers: the worst case of the harness and
the trackers (1200 steps x 40 robots), the policy's own cost excluded -- an upper bound for a
tracker-fed method whose robots all get stuck.

``table``: an ESTIMATE of ``giant_eval --table --workers 2``. A sample of
``GIANT_BENCH_EVAL_SAMPLE`` episodes (default 1) of EVERY cell of the table -- both blocks,
without and with the safety layer, and the ablation -- is run on ``GIANT_BENCH_EVAL_WORKERS``
(default 2) worker processes through the table's own runner, so each episode's time includes
the contention of two workers on two cores. The sampled seeds are the first of the
DEVELOPMENT split (``evaluation.splits``): timing is a look at episodes, and the test split is
for the table alone. The estimate is sum over cells of (mean sampled episode time x the
cell's episode count, ``table.cell_episodes``) / workers -- perfect load balance assumed (the
runner starts the heaviest episodes first). Episode lengths vary with the seed, so the real
figure is the full run; this only says roughly how long it will take. Set
``GIANT_BENCH_EVAL_TABLE=0`` to skip it.

A method whose model is missing (ablation models not trained yet, DRL-Nav before its model
is shipped) is listed under ``missing`` with the reason and left out of both figures.
"""

from __future__ import annotations

import os
import time
from collections import defaultdict

import numpy as np
from giant_experiments.evaluation.harness import EpisodeSpec, run_episode
from giant_experiments.evaluation.methods import DEFAULT_NEIGHBOURS, make_policy
from giant_experiments.evaluation.runner import Job, run_jobs, unavailable
from giant_experiments.evaluation.splits import first_seed
from giant_experiments.evaluation.table import TABLE_METHODS, cell_episodes, grid_cells, paper

TABLE_WORKERS = 2
TARGET_EPISODE_S = 60.0
TARGET_TABLE_MIN = 120.0  # issue 20: the whole table in at most 2 hours on this machine


def _env_int(name: str, default: int) -> int:
    value = os.environ.get(name, "")
    try:
        return int(value) if value else default
    except ValueError as e:
        raise ValueError(f"{name} must be an integer, got {value!r}") from e


def methods() -> list[str]:
    """The table's methods and the ablation's, in table order."""
    return list(dict.fromkeys([*TABLE_METHODS, *paper()["ablation"]["methods"]]))


def circle40(method: str) -> tuple[float, float, int]:
    """(wall seconds, CPU seconds, steps) of one 40-robot circle episode, seed 0."""
    policy = make_policy(method)
    t, c = time.perf_counter(), time.process_time()
    res = run_episode(policy, EpisodeSpec("circle_eval", 40, 0, DEFAULT_NEIGHBOURS[method]),
                      record=True)
    return time.perf_counter() - t, time.process_time() - c, int(len(res.trajectory) - 1)


class StandStill:
    """A policy whose robots never move (the worst case for the episode's length)."""

    name = "stand-still"

    def reset(self, context) -> None:
        self.n = context.n_robots

    def act(self, step) -> np.ndarray:
        return np.zeros((self.n, 2))


def stand_still_circle40() -> tuple[float, float]:
    """(wall, CPU) seconds of a 40-robot circle episode with tracker neighbours, no motion."""
    t, c = time.perf_counter(), time.process_time()
    run_episode(StandStill(), EpisodeSpec("circle_eval", 40, 0, "tracker"))
    return time.perf_counter() - t, time.process_time() - c


def table_estimate(available: list[str], sample: int, workers: int) -> dict:
    """Sample every cell of the table for ``available`` methods; see the module docstring."""
    cells = grid_cells([m for m in TABLE_METHODS if m in available],
                       {m: DEFAULT_NEIGHBOURS[m] for m in DEFAULT_NEIGHBOURS})
    cells = [c for c in cells if c.method in available]
    seed = first_seed("dev")
    jobs = [Job(c.key, c.method, None, EpisodeSpec(c.scenario, c.agents, seed + s, c.neighbours,
                                                   safety=c.safety))
            for c in cells for s in range(sample)]
    t = time.perf_counter()
    walls: dict[str, list[float]] = defaultdict(list)
    cpus: dict[str, list[float]] = defaultdict(list)
    failed = {}
    for r in run_jobs(jobs, workers):
        if "error" in r:
            failed[r["key"]] = r["error"]
        else:
            walls[r["key"]].append(r["wall_s"])
            cpus[r["key"]].append(r["cpu_s"])
    sample_wall = time.perf_counter() - t
    per_cell = {k: sum(v) / len(v) for k, v in walls.items()}
    cpu_cell = {k: sum(v) / len(v) for k, v in cpus.items()}
    episodes = {c.key: cell_episodes(c) for c in cells}
    est_min = sum(episodes[k] * v for k, v in per_cell.items()) / TABLE_WORKERS / 60.0
    est_cpu_min = sum(episodes[k] * v for k, v in cpu_cell.items()) / TABLE_WORKERS / 60.0
    by_method: dict[str, float] = defaultdict(float)
    for c in cells:
        by_method[c.method] += episodes[c.key] * per_cell.get(c.key, 0.0) / 60.0
    return {
        "note": (f"ESTIMATE from {sample} sampled episode(s) per cell (dev seeds from {seed}) "
                 f"on {workers} workers (x each cell's episode count / {TABLE_WORKERS} "
                 "workers, perfect balance assumed); the real figure is the full "
                 "giant_eval --table run"),
        "cells": len(cells), "sampled_episodes": len(jobs), "sample_wall_s": round(sample_wall, 1),
        "estimate_min": round(est_min, 1),
        # From the episodes' CPU time instead of their wall time: on a loaded machine (the
        # training runs) this is the better guess of the wall time on a quiet one.
        "estimate_min_from_cpu": round(est_cpu_min, 1), "target_min": TARGET_TABLE_MIN,
        "target_met": est_min <= TARGET_TABLE_MIN,
        "worker_min_by_method": {m: round(v, 1) for m, v in by_method.items()},
        "episode_s_by_cell": {k: round(v, 2) for k, v in per_cell.items()},
        "episodes_by_cell": episodes,
        "failed": failed,
    }


def run() -> dict:
    """The section's result: ``{"eval": {...}}`` (see the module docstring)."""
    missing = {m: why for m in methods() if (why := unavailable(m)) is not None}
    available = [m for m in methods() if m not in missing]
    episode_s, cpu_s, steps = {}, {}, {}
    for m in available:
        episode_s[m], cpu_s[m], steps[m] = circle40(m)
    still_s, still_cpu_s = stand_still_circle40()
    out: dict = {
        "load_1min": round(os.getloadavg()[0], 2),
        "episode_s_circle40": {m: round(v, 2) for m, v in episode_s.items()},
        "episode_cpu_s_circle40": {m: round(v, 2) for m, v in cpu_s.items()},
        "episode_steps_circle40": steps,
        "target_episode_s": TARGET_EPISODE_S,
        "episode_target_met": all(v <= TARGET_EPISODE_S for v in episode_s.values()),
        "missing": missing,
        "stand_still_s_circle40_tracker": round(still_s, 2),
        "stand_still_cpu_s_circle40_tracker": round(still_cpu_s, 2),
    }
    if os.environ.get("GIANT_BENCH_EVAL_TABLE", "1") != "0":
        out["table"] = table_estimate(available, _env_int("GIANT_BENCH_EVAL_SAMPLE", 1),
                                      _env_int("GIANT_BENCH_EVAL_WORKERS", TABLE_WORKERS))
    return {"eval": out}


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))

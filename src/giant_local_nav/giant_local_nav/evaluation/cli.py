"""``giant_eval``: evaluate a method on a scenario, or regenerate the paper's whole table.

    giant_eval --method giant --scenario circle_eval --agents 20 --episodes 10 --json r.json
    giant_eval --table --episodes 20 --workers 2

Episodes run in-process through the same cores the nodes use (see ``harness``); episode k
of a run uses seed ``--seed + k``, so every episode is reproducible on its own.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from giant_sim.atomic import write_json
from giant_sim.params import ConfigError
from giant_sim.render import render_gif
from giant_sim.scenarios import scenario_names

from .harness import NEIGHBOUR_SOURCES, NOISE_MODES, EpisodeSpec, run_episode
from .methods import DEFAULT_NEIGHBOURS, METHODS, make_policy
from .metrics import aggregate
from .table import bar_charts, grid_cells, load_cell, paper, save_cell, write_table


def _episode(args: tuple) -> dict:
    method, model, spec = args
    res = run_episode(make_policy(method, model), spec)
    return {"summary": res.summary, "records": [r.to_dict() for r in res.records],
            "seed": spec.seed, "wall_s": res.wall_s, "method": res.method}


def run_cell(method: str, model: str | None, scenario: str, agents: int | None,
             episodes: int, seed: int, neighbours: str, noise: str, workers: int,
             progress: bool = True, label: str = "") -> dict:
    """Run ``episodes`` episodes; returns the aggregate row plus per-episode records."""
    from tqdm import tqdm

    from .metrics import RobotRecord

    make_policy(method, model)  # fail fast (unknown method, missing model) before forking
    jobs = [(method, model, EpisodeSpec(scenario, agents, seed + k, neighbours, noise))
            for k in range(episodes)]
    results: list[dict] = []
    bar = tqdm(total=episodes, desc=label or f"{method} {scenario} {agents}", disable=not progress,
               leave=False, dynamic_ncols=True)
    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        it = pool.map(_episode, jobs) if pool else map(_episode, jobs)
        for r in it:
            results.append(r)
            recs = [RobotRecord(**d) for res in results for d in res["records"]]
            agg = aggregate(recs)
            bar.set_postfix(succ=f"{agg['success_rate']:.2f}", coll=f"{agg['collision_rate']:.2f}")
            bar.update(1)
    finally:
        bar.close()
        if pool:
            pool.shutdown(cancel_futures=True)
    recs = [RobotRecord(**d) for res in results for d in res["records"]]
    return {"method": method, "scenario": scenario, "agents": agents, "neighbours": neighbours,
            "noise": noise, "episodes": len(results), "seed": seed, **aggregate(recs),
            "episode_records": [{k: v for k, v in r.items() if k != "records"} for r in results]}


def run_table(args: argparse.Namespace) -> int:
    out = Path(args.out)
    methods = args.methods or ["nh-orca", "drl-nav", "ga3c-cadrl", "giant"]
    neighbours_for = {m: (args.neighbours or DEFAULT_NEIGHBOURS[m]) for m in METHODS}
    rows, missing = [], []
    t0 = time.perf_counter()
    for cell in grid_cells(methods, neighbours_for):
        row = load_cell(out, cell, args.episodes)
        if row is None:
            try:
                row = run_cell(cell.method, None, cell.scenario, cell.agents, args.episodes,
                               args.seed, cell.neighbours, args.noise, args.workers,
                               not args.no_progress, cell.key)
            except Exception as e:  # a missing model must not lose the other cells
                missing.append(f"{cell.key}: {e}")
                continue
            save_cell(out, cell, row)
        rows.append(row)
        write_table(out, rows)
    write_table(out, rows)
    bar_charts(out, rows)
    for scenario, counts in paper()["grid"].items():
        gif = out / f"{scenario}.gif"
        if not gif.exists() and "giant" in methods and not args.no_gif:
            try:
                res = run_episode(make_policy("giant"), EpisodeSpec(
                    scenario, counts[1], args.seed, neighbours_for["giant"], args.noise),
                    record=True)
                render_gif(gif, res.scenario.geometry, res.trajectory, res.scenario.goals, 0.2,
                           res.statuses)
            except Exception as e:
                missing.append(f"gif {scenario}: {e}")
    print(f"giant_eval: table of {len(rows)} cells in {time.perf_counter() - t0:.0f} s -> "
          f"{out / 'table.md'}")
    for m in missing:
        print(f"giant_eval: not evaluated: {m}", file=sys.stderr)
    return 1 if missing else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="giant_eval", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--method", choices=METHODS, default="giant")
    ap.add_argument("--model", help="ONNX model for giant*/drl-nav (default: the shipped one)")
    ap.add_argument("--scenario", default="circle_eval")
    ap.add_argument("--agents", type=int)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--neighbours", choices=NEIGHBOUR_SOURCES,
                    help="tracker (own LiDAR) or truth (+ noise); default per method")
    ap.add_argument("--noise", choices=NOISE_MODES, default="paper")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", help="write per-episode records and the aggregate here")
    ap.add_argument("--gif", help="render one episode (the first seed) to this GIF")
    ap.add_argument("--table", action="store_true", help="run the paper's whole grid")
    ap.add_argument("--methods", nargs="*", choices=METHODS, help="with --table")
    ap.add_argument("--out", default="results", help="with --table: output directory")
    ap.add_argument("--no-gif", action="store_true")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.workers < 1:
        ap.error("--episodes and --workers must be >= 1")
    if args.table:
        return run_table(args)
    if args.scenario not in scenario_names() and not args.scenario.endswith((".yaml", ".yml")):
        ap.error(f"unknown scenario {args.scenario!r}; valid: {', '.join(scenario_names())}")
    neighbours = args.neighbours or DEFAULT_NEIGHBOURS[args.method]
    try:
        row = run_cell(args.method, args.model, args.scenario, args.agents, args.episodes,
                       args.seed, neighbours, args.noise, args.workers, not args.no_progress)
    except (ConfigError, ValueError, RuntimeError, FileNotFoundError) as e:
        print(f"giant_eval: error: {e}", file=sys.stderr)
        return 2
    summary = {k: row[k] for k in ("method", "scenario", "agents", "neighbours", "episodes",
                                   "success_rate", "collision_rate", "stuck_rate",
                                   "extra_time_s", "avg_speed_mps")}
    print(json.dumps(summary, indent=2))
    if args.json:
        write_json(args.json, row)
    if args.gif:
        res = run_episode(make_policy(args.method, args.model), EpisodeSpec(
            args.scenario, args.agents, args.seed, neighbours, args.noise), record=True)
        render_gif(args.gif, res.scenario.geometry, res.trajectory, res.scenario.goals, 0.2,
                   res.statuses)
    return 0


if __name__ == "__main__":
    sys.exit(main())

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
from pathlib import Path

from giant_common.atomic import write_json
from giant_common.robot import shared_params
from giant_sim.render import render_gif
from giant_sim.scenarios import scenario_names

from giant_common.config import ConfigError
from giant_experiments.evaluation.harness import (
    NEIGHBOUR_SOURCES,
    NOISE_MODES,
    EpisodeSpec,
    run_episode,
)
from giant_experiments.evaluation.methods import DEFAULT_NEIGHBOURS, METHODS, make_policy
from giant_experiments.evaluation.runner import run_cell, run_table
from giant_experiments.evaluation.table import TABLE_METHODS


def table(args: argparse.Namespace) -> int:
    """``--table``: the paper's grid (see ``runner.run_table``); 1 if anything is missing."""
    methods = args.methods or list(TABLE_METHODS)
    neighbours_for = {m: (args.neighbours or DEFAULT_NEIGHBOURS[m]) for m in METHODS}
    _, problems = run_table(Path(args.out), methods, neighbours_for, args.episodes, args.seed,
                            args.noise, args.workers, gif=not args.no_gif,
                            progress=not args.no_progress)
    for m in problems:
        print(f"giant_eval: not evaluated: {m}", file=sys.stderr)
    return 1 if problems else 0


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
        return table(args)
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
        render_gif(args.gif, res.scenario.geometry, res.trajectory, res.scenario.goals,
                   shared_params().robot.radius, res.statuses)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``giant_eval``: evaluate a method on a scenario, or regenerate the paper's whole table.

    giant_eval --method giant --scenario circle_eval --agents 20 --episodes 10 --json r.json
    giant_eval --method nh-orca --safety on --scenario doorway_eval --agents 10
    giant_eval --table --workers 2
    giant_eval --method giant --suite config/generalisation.yaml --json g.json

Episodes run in-process through the same cores the nodes use (see ``harness``); episode k
of a run uses seed ``--seed + k``, so every episode is reproducible on its own.

--table runs the paper's grid (paper_table.yaml: 30 episodes per cell, 250 for the doorway-15
ablation) twice, the methods alone (comparable with the paper) and with the safety layer,
on the TEST split, resumably (cells/ under --out); every rate with a 95 % bootstrap interval
over episodes.

--suite runs the cells of a development-split suite file (layouts never trained or tuned on,
for instance) and exits 1 when a cell misses the file's success / collision target.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import textwrap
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
from giant_experiments.evaluation.splits import SPLIT_RULE, SPLITS, check_seeds, first_seed
from giant_experiments.evaluation.table import TABLE_METHODS

SAFETY_MODES = {"on": (True,), "off": (False,), "both": (False, True)}


def table(args: argparse.Namespace) -> int:
    """``--table``: the paper's grid (see ``runner.run_table``); 1 if anything is missing."""
    methods = args.methods or list(TABLE_METHODS)
    neighbours_for = {m: (args.neighbours or DEFAULT_NEIGHBOURS[m]) for m in METHODS}
    if args.split != "test":
        print("giant_eval: --table on the development split: for tuning only, never publish "
              "it (published figures use --split test)", file=sys.stderr)
    _, problems = run_table(Path(args.out), methods, neighbours_for, args.episodes, args.seed,
                            args.noise, args.workers, gif=not args.no_gif,
                            progress=not args.no_progress,
                            ablation_episodes=args.ablation_episodes,
                            safety=SAFETY_MODES[args.safety or "both"],
                            run=not args.publish_only)
    if args.publish_only:
        return 0
    for m in problems:
        print(f"giant_eval: not evaluated: {m}", file=sys.stderr)
    return 1 if problems else 0


def suite(args: argparse.Namespace) -> int:
    """``--suite FILE``: every cell of a development-split suite (the format of
    ``config/dev_suite.yaml``, e.g. ``config/generalisation.yaml``) for one method; 1 if a
    cell misses the suite's target."""
    from giant_common.provenance import stamp

    from giant_experiments.training import dev_suite

    try:
        s = dev_suite.load_dev_suite(args.suite)
        # the command line wins over the file, as a -p wins over a params file
        given = {"workers": args.workers if args.workers_given else None,
                 "neighbours": args.neighbours, "noise": args.noise}
        s = dataclasses.replace(s, **{k: v for k, v in given.items() if v is not None})
        result = dev_suite.evaluate_method(args.method, args.model, s,
                                           safety=args.safety == "on")
    except (ConfigError, ValueError, RuntimeError, FileNotFoundError) as e:
        print(f"giant_eval: error: {e}", file=sys.stderr)
        return 2
    print(f"{'cell':24s} {'episodes':>8s} {'success %':>22s} {'collision %':>12s} "
          f"{'static/robot':>13s} target")
    for c in result["cells"]:
        lo, hi = c["success_rate_ci95"]
        w = c["collisions_with"]
        print(f"{c['key']:24s} {c['episodes']:8d} {100 * c['success_rate']:7.1f} "
              f"[{100 * lo:5.1f}, {100 * hi:5.1f}] {100 * c['collision_rate']:12.1f} "
              f"{w['static']:>6d}/{w['robot']:<6d} {'met' if c['meets_target'] else 'MISSED'}")
    o = result["overall"]
    print(f"overall: {o['robots']} robots, success {100 * o['success_rate']:.1f} %, "
          f"collisions {100 * o['collision_rate']:.1f} %; target: success >= "
          f"{100 * s.success_min:g} %, collisions <= {100 * s.collision_max:g} % per cell")
    if args.json:
        write_json(args.json, {"suite": str(args.suite), **result, "provenance": stamp(
            ["giant_eval", *(args.argv or [])])})
    return 0 if all(c["meets_target"] for c in result["cells"]) else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="giant_eval", description=__doc__,
                                 epilog=textwrap.fill(SPLIT_RULE, 79),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--method", choices=METHODS, default="giant")
    ap.add_argument("--model", help="ONNX model for giant*/drl-nav (default: the shipped one)")
    ap.add_argument("--scenario", default="circle_eval")
    ap.add_argument("--agents", type=int)
    ap.add_argument("--episodes", type=int,
                    help="episodes (default 10; with --table: per grid cell, paper_table.yaml)")
    ap.add_argument("--ablation-episodes", type=int,
                    help="with --table: episodes of the ablation cells (paper_table.yaml)")
    ap.add_argument("--split", choices=SPLITS,
                    help="seed split (default: dev, or test with --table); see below")
    ap.add_argument("--seed", type=int, help="first seed (default: the split's first)")
    ap.add_argument("--safety", choices=tuple(SAFETY_MODES),
                    help="the method's commands through the safety layer (on) or not (off, "
                         "the default: the method alone); --table: both blocks by default")
    ap.add_argument("--neighbours", choices=NEIGHBOUR_SOURCES,
                    help="tracker (own LiDAR) or truth (+ noise); default per method")
    ap.add_argument("--noise", choices=NOISE_MODES,
                    help="the paper's observation noise or none (default: paper, or the "
                         "suite file's)")
    ap.add_argument("--workers", type=int,
                    help="worker processes (default 1; with --table: one per CPU core)")
    ap.add_argument("--json", help="write per-episode records and the aggregate here")
    ap.add_argument("--gif", help="render one episode (the first seed) to this GIF")
    ap.add_argument("--table", action="store_true", help="run the paper's whole grid")
    ap.add_argument("--methods", nargs="*", choices=METHODS, help="with --table")
    ap.add_argument("--out", default="results", help="with --table: output directory")
    ap.add_argument("--no-gif", action="store_true")
    ap.add_argument("--publish-only", action="store_true",
                    help="with --table: write the tables from the cells already stored under "
                         "--out and run no episode")
    ap.add_argument("--suite", metavar="FILE",
                    help="run every cell of a development-split suite YAML (the format of "
                         "config/dev_suite.yaml, e.g. config/generalisation.yaml) for --method")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    args.workers_given = args.workers is not None
    args.workers = args.workers or ((os.cpu_count() or 1) if args.table else 1)
    if args.workers < 1 or any(n is not None and n < 1 for n in (args.episodes,
                                                                   args.ablation_episodes)):
        ap.error("--episodes, --ablation-episodes and --workers must be >= 1")
    if args.suite:
        if args.table or args.safety == "both":
            ap.error("--suite runs one method, alone (--safety off) or with the layer (on)")
        if args.seed is not None or args.episodes is not None or args.split is not None:
            ap.error("--suite takes its seeds and episodes from the suite file; drop --seed, "
                     "--episodes and --split (--neighbours, --noise and --workers override "
                     "the file)")
        return suite(args)
    args.noise = args.noise or "paper"
    args.split = args.split or ("test" if args.table else "dev")
    args.seed = first_seed(args.split) if args.seed is None else args.seed
    if args.table:
        most = max(args.episodes or 0, args.ablation_episodes or 0, _table_episodes())
        try:
            check_seeds(args.split, args.seed, most)
        except ValueError as e:
            ap.error(str(e))
        return table(args)
    args.episodes = args.episodes or 10
    if args.safety == "both":
        ap.error("--safety both is for --table; one method runs with --safety on or off")
    try:
        check_seeds(args.split, args.seed, args.episodes)
    except ValueError as e:
        ap.error(str(e))
    if args.split == "test":
        print("giant_eval: TEST split: for reproducing published figures only; tune and "
              "choose on --split dev", file=sys.stderr)
    safety = args.safety == "on"
    if args.scenario not in scenario_names() and not args.scenario.endswith((".yaml", ".yml")):
        ap.error(f"unknown scenario {args.scenario!r}; valid: {', '.join(scenario_names())}")
    neighbours = args.neighbours or DEFAULT_NEIGHBOURS[args.method]
    try:
        row = run_cell(args.method, args.model, args.scenario, args.agents, args.episodes,
                       args.seed, neighbours, args.noise, args.workers, not args.no_progress,
                       safety=safety)
    except (ConfigError, ValueError, RuntimeError, FileNotFoundError) as e:
        print(f"giant_eval: error: {e}", file=sys.stderr)
        return 2
    summary = {k: row[k] for k in ("method", "safety", "scenario", "agents", "neighbours",
                                   "split", "seed", "episodes", "success_rate",
                                   "success_rate_ci95", "collision_rate", "stuck_rate",
                                   "extra_time_s", "avg_speed_mps")}
    print(json.dumps(summary, indent=2))
    if args.json:
        write_json(args.json, row)
    if args.gif:
        res = run_episode(make_policy(args.method, args.model, safety=safety), EpisodeSpec(
            args.scenario, args.agents, args.seed, neighbours, args.noise, safety=safety),
            record=True)
        render_gif(args.gif, res.scenario.geometry, res.trajectory, res.scenario.goals,
                   shared_params().robot.radius, res.statuses)
    return 0


def _table_episodes() -> int:
    """The most episodes paper_table.yaml gives a table cell (for the seed-range check)."""
    from giant_experiments.evaluation.table import paper

    p = paper()
    return max(int(p["episodes"]), int(p["ablation"]["episodes"]))


if __name__ == "__main__":
    sys.exit(main())

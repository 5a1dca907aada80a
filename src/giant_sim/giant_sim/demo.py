"""``giant_demo``: run a scenario headless and write a picture, a GIF and the outcome.

The simulator alone, with no ROS and no model: the robots are driven in-process by the
built-in goal-seeking controller (giant_sim.controllers), so that giant_sim can be tried and
its layouts looked at by itself. ``make demo`` runs the whole stack over DDS instead.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from giant_common.atomic import write_json

from giant_common.config import ConfigError, config_dir, load_yaml
from giant_sim.controllers import goal_seeking
from giant_sim.episode import run_episode
from giant_sim.lidar import beam_angles
from giant_sim.render import render_gif, render_png
from giant_sim.scenarios import load_scenario
from giant_sim.world import World

DEFAULTS = {"scenario": "circle_eval", "agents": 10, "seed": 0, "noise": True,
            "max_time_s": 60.0, "output_dir": "results/demo"}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="giant_demo", description=__doc__)
    ap.add_argument("--config", default=None, help="demo YAML (default config/demo.yaml)")
    ap.add_argument("--scenario")
    ap.add_argument("--agents", type=int)
    ap.add_argument("--seed", type=int)
    ap.add_argument("--output-dir")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        cfg = dict(DEFAULTS)
        doc = load_yaml(args.config or config_dir() / "demo.yaml")
        if not isinstance(doc, dict):
            raise ConfigError(f"{args.config}: the demo config must be a mapping")
        unknown = sorted(set(doc) - set(DEFAULTS))
        if unknown:
            raise ConfigError(f"{args.config}: unknown keys {unknown}; accepted: {list(DEFAULTS)}")
        cfg.update(doc)
        for k in ("scenario", "agents", "seed"):
            if getattr(args, k) is not None:
                cfg[k] = getattr(args, k)
        if args.output_dir:
            cfg["output_dir"] = args.output_dir
        sc = load_scenario(cfg["scenario"], agents=cfg["agents"], seed=cfg["seed"])
    except ConfigError as e:
        print(f"giant_demo: error: {e}", file=sys.stderr)
        return 2
    world = World(sc, seed=cfg["seed"], noise=bool(cfg["noise"]))
    angles = beam_angles(world.params.lidar)

    def controller(obs, w):
        return goal_seeking(obs.poses, w.goals, obs.scans, angles, w.params.robot)

    t0 = time.perf_counter()
    rec = run_episode(world, controller, float(cfg["max_time_s"]))
    wall = time.perf_counter() - t0
    out = Path(cfg["output_dir"])
    png = render_png(out / "demo.png", sc.geometry, rec.trajectory, sc.goals,
                     world.params.robot.radius, rec.status)
    gif = render_gif(out / "demo.gif", sc.geometry, rec.trajectory, sc.goals,
                     world.params.robot.radius, rec.statuses)
    summary = {"scenario": sc.name, "seed": cfg["seed"], "controller": "goal_seeking (built-in)",
               **rec.summary(), "wall_time_s": round(wall, 3),
               "picture": str(png), "animation": str(gif)}
    write_json(out / "demo.json", summary)
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``giant_bringup``: bring up the whole stack over DDS, run episodes, report the metrics.

    giant_bringup                                   # config/bringup.yaml
    giant_bringup --scenario doorway_eval --agents 5 --episodes 10 --output results/dds
    giant_bringup --clock realtime --grouping per_robot --agents 3 --record run.mcap

Prints one line per episode and, at the end, the metrics as JSON (the same keys as
giant_eval); writes ``<output>/<name>.json`` (+ .png, .gif). Exit status: see
:class:`giant_bringup.stack.runner.ExitCode` (README "Bringup").
"""

from __future__ import annotations

import argparse
import json
import signal
import sys

import yaml

from giant_bringup.stack.config import CLOCKS, GROUPINGS, NEIGHBOURS, load_config
from giant_common.config import ConfigError


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="giant_bringup", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", help="bringup YAML (default config/bringup.yaml)")
    ap.add_argument("--scenario", help="scenario name or YAML path")
    ap.add_argument("--agents", type=int, help="robot count (0: the scenario's)")
    ap.add_argument("--seed", type=int, help="seed of episode 0 (episode k: seed + k)")
    ap.add_argument("--episodes", type=int)
    ap.add_argument("--clock", choices=CLOCKS)
    ap.add_argument("--grouping", choices=GROUPINGS)
    ap.add_argument("--neighbours", choices=NEIGHBOURS)
    ap.add_argument("--model", help="ONNX policy ('' = the shipped model)")
    ap.add_argument("--max-time", type=float, dest="max_time_s",
                    help="episode time limit in sim seconds (0: robot.yaml's)")
    ap.add_argument("--output", dest="output_dir", help="output directory")
    ap.add_argument("--name", dest="output_name", help="base name of the result files")
    ap.add_argument("--record", metavar="PATH", help="record every topic to this MCAP file")
    ap.add_argument("--respawn", action="store_true", default=None,
                    help="restart a child that dies during an episode")
    ap.add_argument("--keep-running", dest="keep_running", action="store_true", default=None,
                    help="a child that died and is not restarted: its robots stop, the others "
                    "finish the episode (exit 4 at the end)")
    ap.add_argument("--param", action="append", default=[], metavar="NODE.NAME=VALUE",
                    help="extra ROS parameter for sim|planner|tracker|local_nav, e.g. "
                    "planner.replan.distance=0.0 (VALUE is YAML)")
    return ap.parse_args(argv)


def param_overrides(items: list[str]) -> dict:
    """``--param planner.replan.distance=0.0`` -> {"parameters.planner.replan.distance": 0.0}."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        node = name.split(".", 1)[0]
        if not sep or "." not in name or node not in ("sim", "planner", "tracker", "local_nav"):
            raise ConfigError(f"--param {item!r}: expected NODE.NAME=VALUE with NODE one of "
                              "sim, planner, tracker, local_nav")
        try:
            out[f"parameters.{name}"] = yaml.safe_load(value)
        except yaml.YAMLError as e:
            raise ConfigError(f"--param {item!r}: VALUE is not YAML: {e}") from e
    return out


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    from giant_bringup.stack.runner import (  # after parsing: --help stays quick
        Bringup,
        BringupError,
        ExitCode,
    )

    overrides = {k: v for k, v in vars(args).items()
                 if k not in ("config", "respawn", "keep_running", "param")}
    overrides["respawn.enabled"] = args.respawn
    overrides["respawn.keep_running"] = args.keep_running
    try:
        overrides.update(param_overrides(args.param))
        cfg = load_config(args.config, overrides)
        bringup = Bringup(cfg)
    except ConfigError as e:
        print(f"giant_bringup: error: {e}", file=sys.stderr)
        return int(ExitCode.CONFIG)
    except BringupError as e:
        print(f"giant_bringup: error: {e}", file=sys.stderr)
        return int(e.code)

    def on_signal(signum, frame):   # noqa: ARG001 - signal handler signature
        # The first signal stops the run; later ones must not cut the orderly stop short
        # (it is bounded: every child is gone within 5 s).
        bringup.request_stop(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        run = bringup.run()
    except Exception:
        bringup.close()
        raise
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print(json.dumps({"bringup": {"scenario": cfg.scenario, "agents": bringup.n,
                                  "clock": cfg.clock, **run.metrics,
                                  "exit_code": int(run.exit_code)}}, indent=2))
    if run.exit_code != ExitCode.OK:
        print(f"giant_bringup: exit {int(run.exit_code)} ({run.exit_code.name}): {run.reason}",
              file=sys.stderr)
    return int(run.exit_code)


if __name__ == "__main__":
    sys.exit(main())

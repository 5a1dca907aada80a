"""``giant_bench faults``: fault tolerance figures. Long: not in the default set.

* ``fuzz_cases`` / ``fuzz_crashes`` / ``fuzz_property_failures``: every listed malformed
  message plus ``FUZZ_EXAMPLES`` hypothesis-drawn ones per node, through the real node
  classes in this process (:mod:`giant_bringup.faults.rig`); a crash is an exception
  escaping a callback, a property failure any other broken rule (robot not stopped, other
  robot not served, warning not naming the field, no recovery).
* ``kill_recovery_s``: 2 robots on the circle in real time, one process per node per robot,
  respawn on; local_nav_node[robot_0] is SIGKILLed 2 s into the episode; sim seconds from
  the kill until robot_0 drives again (watchdog stop, runner's report, restart, readiness).
  ``kill_recovery_tracker_s``: the same for tracker_node[robot_1].
* ``success_10pct_loss``: circle-10 in lockstep over DDS (``giant_bringup --param
  sim.scan_drop_fraction=0.1``), success over ``LOSS_EPISODES`` episodes.
* ``soak_rss_growth`` and friends: :mod:`giant_bringup.faults.soak` for ``SOAK_S``.

Timings depend on the machine's load (``load_1min``): measure on a quiet machine.
``python -m giant_bringup.bench.faults --short`` checks the section in a few minutes
(fewer fuzz cases, one loss episode, a 90 s soak); ``GIANT_BENCH_FAULTS=short giant_bench
faults`` does the same through giant_bench.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from giant_common.domain import claim_domain, ensure_domain_env

FUZZ_EXAMPLES = 300        # drawn cases per node on top of the ~300 listed ones
LOSS_EPISODES = 3          # 30 robots: one failure moves the rate by 3.3 points
LOSS_FRACTION = 0.1
SOAK_S = 1800.0            # the 30 minutes
SHORT = {"fuzz_examples": 40, "loss_episodes": 1, "soak_s": 90.0}


def fuzz_figures(examples: int) -> dict:
    from giant_bringup.faults.fuzz import fuzz
    from giant_bringup.faults.rig import node_rigs

    t0 = time.perf_counter()
    with node_rigs() as rigs:
        results = fuzz(rigs, examples)
    bad = [r for r in results if r.problems]
    return {"fuzz_cases": len(results), "fuzz_crashes": sum(r.crashed for r in results),
            "fuzz_property_failures": len(bad),
            "fuzz_failures_first": [f"{r.node} {r.mutation} = {r.value!r}: {r.problems[0]}"
                                    for r in bad[:5]],
            "fuzz_wall_s": round(time.perf_counter() - t0, 1)}


def kill_figures(out: Path) -> dict:
    from giant_bringup.faults.process import kill_during_episode
    from giant_bringup.stack import load_config

    figures = {}
    for key, victim in (("kill_recovery_s", "local_nav_node[robot_0]"),
                        ("kill_recovery_tracker_s", "tracker_node[robot_1]")):
        cfg = load_config(overrides={
            "agents": 2, "scenario": "circle_eval", "clock": "realtime", "grouping": "per_robot",
            "respawn.enabled": True, "episodes": 1, "output_dir": str(out / key),
            "render.png": False, "render.gif": False})
        rep = kill_during_episode(cfg, victim, 2.0, echo=lambda _t: None)
        figures[key] = None if rep.recovery_s is None else round(rep.recovery_s, 2)
        figures[key.replace("_s", "_detail")] = rep.to_dict()
    return figures


def loss_figures(out: Path, episodes: int) -> dict:
    """circle-10 lockstep over DDS with a share of the scans withheld by sim_node."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(claim_domain()))
    cmd = [str(Path(sys.executable).parent / "giant_bringup"), "--agents", "10",
           "--scenario", "circle_eval", "--clock", "lockstep", "--episodes", str(episodes),
           "--param", f"sim.scan_drop_fraction={LOSS_FRACTION}", "--output", str(out / "loss")]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=3600)
    try:
        doc = json.loads((out / "loss" / "bringup.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {"success_10pct_loss": None, "loss_error": r.stderr[-1500:]}
    m = doc["metrics"]
    return {"success_10pct_loss": m.get("success_rate"), "loss_episodes": m.get("episodes"),
            "loss_collision_rate": m.get("collision_rate"), "loss_exit_code": r.returncode}


def measure(fuzz_examples: int = FUZZ_EXAMPLES, loss_episodes: int = LOSS_EPISODES,
            soak_s: float = SOAK_S) -> dict:
    from giant_bringup.faults.soak import soak

    out: dict = {}
    ensure_domain_env()   # the kill runs' bringups inherit it: no other run may hear them
    with tempfile.TemporaryDirectory(prefix="giant_faults_") as tmp:
        work = Path(tmp)
        out.update(fuzz_figures(fuzz_examples))
        out.update(kill_figures(work))
        out.update(loss_figures(work, loss_episodes))
        out.update(soak(soak_s).summary())
    out["load_1min"] = round(os.getloadavg()[0], 2)
    return out


def run() -> dict:
    """The ``giant_bench`` section (``GIANT_BENCH_FAULTS=short`` for the quick check)."""
    opts = SHORT if os.environ.get("GIANT_BENCH_FAULTS") == "short" else {}
    return {"faults": measure(**opts)}


run.in_default = False     # half an hour: giant_bench runs it only when named


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--short", action="store_true", help="a quick check of the section")
    ap.add_argument("--fuzz-examples", type=int, help=f"per node (default {FUZZ_EXAMPLES})")
    ap.add_argument("--loss-episodes", type=int, help=f"default {LOSS_EPISODES}")
    ap.add_argument("--soak-s", type=float, help=f"soak wall seconds (default {SOAK_S:.0f})")
    args = ap.parse_args(argv)
    opts = dict(SHORT) if args.short else {}
    for k in ("fuzz_examples", "loss_episodes", "soak_s"):
        if getattr(args, k) is not None:
            opts[k] = getattr(args, k)
    print(json.dumps({"faults": measure(**opts)}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

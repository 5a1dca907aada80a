"""``giant_bench localisation``: the whole stack with drifting odometry and an off-centre LiDAR.

Every condition is ``giant_bringup`` over DDS (lockstep, ``EPISODES`` episodes of circle_eval
with ``AGENTS`` robots from the DEVELOPMENT-split seed ``SEED``), differing only in
``--param`` overrides:

* ``baseline``: as shipped (odometry is the map pose, LiDAR at the centre);
* ``drift_odom_only``: odometry drifts (sim ``odom_drift``), the nodes use odometry alone;
* ``drift_amcl``: the same drift, sim publishes ``amcl_pose`` and the nodes correct their
  odometry by it (``localisation.pose_topic: amcl_pose``);
* ``mount_set``: the LiDAR sits at ``MOUNT`` (sim raycasts from there) and the nodes know it
  (an RPLIDAR-style scanner mounted with its zero angle to the rear, as many are);
* ``mount_unset``: the same LiDAR, the nodes assume it is at the centre.

Figures per condition: success, collision and stuck rates and the mean / max true final
distance to the goal. Long (minutes): not in giant_bench's default set. Writes
``results/localisation/localisation.json`` stamped with CPU model, date and git commit:
``python -m giant_bringup.bench.localisation`` (``--episodes``, ``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from giant_common.atomic import write_text
from giant_common.domain import claim_domain
from giant_common.provenance import stamp

SCENARIO, AGENTS, SEED, EPISODES = "circle_eval", 5, 100000, 3
MOUNT = (-0.10, 0.03, math.pi)      # m, m, rad: 10 cm back, its zero angle to the rear
NODES = ("planner", "tracker", "local_nav")
DRIFT = ["sim.odom_drift.enabled=true"]
AMCL = ["sim.amcl_pose.enabled=true"] + [f"{n}.localisation.pose_topic=amcl_pose"
                                         for n in NODES]
SIM_MOUNT = [f"sim.lidar.mount_{k}={v}" for k, v in zip(("x", "y", "yaw"), MOUNT, strict=True)]
NODE_MOUNT = [f"{n}.lidar.mount_{k}={v}" for n in ("tracker", "local_nav")
              for k, v in zip(("x", "y", "yaw"), MOUNT, strict=True)]
NODE_CENTRED = [f"{n}.lidar.mount_{k}=0.0" for n in ("tracker", "local_nav")
                for k in ("x", "y", "yaw")]
CONDITIONS = {
    "baseline": [],
    "drift_odom_only": DRIFT,
    "drift_amcl": DRIFT + AMCL,
    "mount_set": SIM_MOUNT + NODE_MOUNT,
    "mount_unset": SIM_MOUNT + NODE_CENTRED,
}


def condition(name: str, params: list[str], episodes: int, out: Path) -> dict:
    """One giant_bringup run; its metrics and per-robot final goal distances."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(claim_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmd = [str(Path(sys.executable).parent / "giant_bringup"), "--scenario", SCENARIO,
           "--agents", str(AGENTS), "--seed", str(SEED), "--episodes", str(episodes),
           "--clock", "lockstep", "--output", str(out), "--name", name]
    for p in params:
        cmd += ["--param", p]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    path = out / f"{name}.json"
    if not path.is_file():
        return {"error": f"giant_bringup exit {r.returncode}: {r.stderr[-2000:]}"}
    doc = json.loads(path.read_text())
    dist = [rb["final_goal_distance_m"] for e in doc["episodes"]
            for rb in e.get("robots_detail", []) if rb.get("final_goal_distance_m") is not None]
    m = doc["metrics"]
    return {"params": params, "exit_code": doc["exit_code"], "exit_reason": doc.get("exit_reason"),
            "success_rate": m.get("success_rate"), "collision_rate": m.get("collision_rate"),
            "stuck_rate": m.get("stuck_rate"), "robots": m.get("robots"),
            "episodes": m.get("episodes"),
            **{k: m.get(k) for k in ("success_rate_ci95", "collision_rate_ci95",
                                     "stuck_rate_ci95")},
            "final_goal_distance_mean_m": round(sum(dist) / len(dist), 4) if dist else None,
            "final_goal_distance_max_m": round(max(dist), 4) if dist else None}


def measure(episodes: int = EPISODES, names: list[str] | None = None) -> dict:
    figures: dict = {"scenario": SCENARIO, "agents": AGENTS, "seed": SEED, "episodes": episodes,
                     "clock": "lockstep", "mount": list(MOUNT), "provenance": stamp(),
                     "conditions": {}}
    with tempfile.TemporaryDirectory(prefix="giant_loc_") as tmp:
        for name in names or list(CONDITIONS):
            figures["conditions"][name] = condition(name, CONDITIONS[name], episodes, Path(tmp))
    return figures


def run() -> dict:
    """The ``giant_bench`` section."""
    return {"localisation": measure()}


run.in_default = False     # minutes of DDS episodes: giant_bench runs it only when named


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=EPISODES)
    ap.add_argument("--conditions", nargs="*", choices=list(CONDITIONS))
    ap.add_argument("--out", default="results/localisation/localisation.json")
    args = ap.parse_args(argv)
    figures = measure(args.episodes, args.conditions)
    text = json.dumps({"localisation": figures}, indent=2)
    write_text(args.out, text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

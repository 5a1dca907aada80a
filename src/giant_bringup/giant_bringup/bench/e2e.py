"""``giant_bench e2e``: the whole stack over DDS in real time, 10 robots, scan-to-cmd_vel.

Brings up sim_node (circle_eval, 10 robots, ``clock_mode: realtime``, the paper's noise),
one planner_node, one tracker_node and one local_nav_node serving all ten robots (the
shipped GIANT model), each a separate process joined only by DDS on a private domain, and
lets them run. The shared probe (:mod:`giant_bringup.probe`) in this process subscribes to
every robot's ``scan`` and ``cmd_vel`` and keeps, per message, the DDS source timestamp
(when the publisher called publish) and the reception time, both on the host's system
clock. Once every robot drives (non-zero cmd_vel), ``MEASURE_S`` seconds of traffic are
scored by :mod:`giant_bringup.latency`: scan-to-cmd_vel latency p50/p99 over all robots
and periods, and the fraction of 10 Hz control periods in which a robot received no
command before the simulator's next step. Targets: p99 <= 20 ms, missed <= 1 %.

The figures depend on the machine's load: measure on a quiet machine. ``load_1min`` in the
output is the 1-minute load average when the measurement ended. Run it alone with
``giant_bench e2e`` or ``python -m giant_bringup.bench.e2e [--seconds S]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

from giant_common.robot import shared_params

from giant_bringup.probe import open_probe

ROBOTS = 10
SCENARIO = "circle_eval"
SEED = 0
MEASURE_S = 20.0          # 200 periods x 10 robots: p99 rests on the 20 slowest answers
START_TIMEOUT_S = 60.0    # process start, model load, first plans (slow on a loaded machine)
LOG_TAIL_CHARS = 2000


def _cpu_s(pid: int | None) -> float | None:
    """CPU seconds (user + system) a process has used so far, from /proc (Linux)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, TypeError):
        return None


def _check_alive(bringup) -> None:
    for c in bringup.children:
        if not c.alive:
            tail = c.log_path.read_text()[-LOG_TAIL_CHARS:] if c.log_path.exists() else ""
            raise RuntimeError(f"e2e: {c.name} exited ({c.returncode}) during the run:\n{tail}")


def measure(seconds: float = MEASURE_S, robots: int = ROBOTS, scenario: str = SCENARIO,
            seed: int = SEED) -> dict:
    """Bring the stack up with giant_bringup's runner, score ``seconds`` of real-time traffic."""
    from giant_bringup.stack import Bringup, load_config

    dt = shared_params().robot.dt
    pn = open_probe("e2e_probe", robots)
    probe, executor = pn.probe, pn.executor
    cpu: dict[str, float] = {}
    try:
        with tempfile.TemporaryDirectory(prefix="giant_e2e_") as tmp:
            cfg = load_config(overrides={
                "scenario": scenario, "agents": robots, "seed": seed, "episodes": 1,
                "clock": "realtime", "grouping": "per_package", "record": "",
                "output_dir": tmp, "render.png": False, "render.gif": False})
            rtf = cfg.real_time_factor
            with Bringup(cfg, env={"ROS_DOMAIN_ID": str(pn.domain)}, echo=lambda _t: None) as b:
                b.launch(0)
                b.wait_ready()
                b.begin()
                deadline = time.monotonic() + START_TIMEOUT_S
                while not all(probe.moving):
                    _check_alive(b)
                    if time.monotonic() > deadline:
                        idle = [i for i, m in enumerate(probe.moving) if not m]
                        raise RuntimeError(f"e2e: robots {idle} did not start driving within "
                                           f"{START_TIMEOUT_S} s (logs: {b.out / 'logs'})")
                    executor.spin_once(timeout_sec=0.05)
                cpu0 = {c.name: _cpu_s(c.pid) for c in b.children}
                probe.recording = True
                end = time.monotonic() + seconds
                while time.monotonic() < end:
                    executor.spin_once(timeout_sec=0.05)
                    status = b.watch.status()
                    if status is not None and status.held:   # every robot arrived: no scans
                        break
                probe.recording = False
                measured = seconds - max(end - time.monotonic(), 0.0)
                periods = measured / (dt / rtf)
                for c in b.children:
                    before, after = cpu0.get(c.name), _cpu_s(c.pid)
                    if before is not None and after is not None:
                        cpu[c.name] = round((after - before) / periods * 1e3, 2)
                _check_alive(b)
    finally:
        pn.close()
    out = probe.score(int(round(dt / rtf * 1e9)))   # one simulator step in wall time
    out.update(cpu_ms_per_period=cpu, robots=robots, scenario=scenario,
               seconds=round(measured, 1), load_1min=round(os.getloadavg()[0], 2))
    return out


def run() -> dict:
    """The ``giant_bench`` section."""
    return {"e2e": measure()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=MEASURE_S, help="measured traffic (s)")
    ap.add_argument("--robots", type=int, default=ROBOTS)
    args = ap.parse_args(argv)
    print(json.dumps({"e2e": measure(args.seconds, args.robots)}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

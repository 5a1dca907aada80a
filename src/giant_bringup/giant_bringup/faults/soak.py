"""Soak: back-to-back real-time circle-10 episodes against long-lived node processes.

The bringup gives every episode fresh processes, which would hide a slow leak. Here
planner_node, tracker_node and local_nav_node (one multi-robot process each, as the bringup
starts them for 10 robots) live for the whole soak, and each episode is a new sim_node
(seed k, real time, holding at the episode's end): to the long-lived nodes an episode
boundary is a simulator restart -- the clock jumps back to 0, robots teleport, new goals
and the same map arrive -- which they must also survive. Per episode the soak records

* the outcome from ``/episode_status`` (success = arrived within the time limit),
* scan-to-cmd_vel latency (p50, p99) with the shared probe and scoring (``probe``),
* the resident set size (VmRSS) of every long-lived node process.

``soak_rss_growth`` is the largest relative RSS growth of a node process from the end of
the first episode (after warm-up: models loaded, caches filled) to the end of the last.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from giant_common.atomic import write_text
from giant_common.robot import shared_params
from giant_sim.world import ARRIVED

from giant_bringup.probe import Probe, open_probe
from giant_bringup.stack import load_config
from giant_bringup.stack.layout import SIM, ChildSpec, child_specs, params_document
from giant_bringup.stack.processes import Child, find_executable, stop_children

ROBOTS = 10
ROBOT_NS = "robot_"        # the simulator's robot namespaces: /robot_0, /robot_1, ...
SCENARIO = "circle_eval"
EPISODE_WALL_S = 240.0     # a real-time episode: the 120 s limit plus start-up, with margin
MIN_EPISODES = 2           # growth needs a warm baseline (end of episode 1) and a later value


def rss_mb(pid: int) -> float | None:
    """Resident set size of a process (MB), from /proc; None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


@dataclass
class SoakResult:
    episodes: list[dict] = field(default_factory=list)
    rss_mb: dict[str, list[float]] = field(default_factory=dict)   # per process, per episode
    wall_s: float = 0.0
    error: str = ""
    log_dir: str = ""           # every process's log and parameter file

    def growth(self) -> dict[str, float]:
        """Relative RSS growth per process, end of episode 1 -> end of the last."""
        return {name: round((v[-1] - v[0]) / v[0], 4) for name, v in self.rss_mb.items()
                if len(v) >= 2 and v[0] > 0}

    def summary(self) -> dict:
        lat = [e["latency_p99_ms"] for e in self.episodes if e.get("latency_p99_ms") is not None]
        t = [e["end_s"] for e in self.episodes if e.get("latency_p99_ms") is not None]
        slope = (float(np.polyfit(np.array(t) / 3600.0, lat, 1)[0])
                 if len(lat) >= 3 else None)        # ms per hour of soak
        g = self.growth()
        ok = [e["success_rate"] for e in self.episodes]
        return {"soak_log_dir": self.log_dir,
                "soak_rss_growth": max(g.values()) if g else None,
                "soak_rss_growth_per_process": g,
                "soak_rss_mb": {k: [round(x, 1) for x in v] for k, v in self.rss_mb.items()},
                "soak_episodes": len(self.episodes), "soak_wall_s": round(self.wall_s, 1),
                "soak_success_rate": round(float(np.mean(ok)), 4) if ok else None,
                "soak_latency_p50_ms": [e.get("latency_p50_ms") for e in self.episodes],
                "soak_latency_p99_ms": [e.get("latency_p99_ms") for e in self.episodes],
                "soak_latency_p99_trend_ms_per_h": None if slope is None else round(slope, 2),
                "soak_scans_received": [e.get("scans_received") for e in self.episodes],
                "soak_foreign_publishers": sum(
                    max(e.get("scan_publishers", 0), e.get("cmd_vel_publishers", 0)) > 1
                    for e in self.episodes),      # episodes where another run shared the domain
                "soak_error": self.error}


def _child(spec: ChildSpec, env: dict, tmp: Path, tag: str) -> Child:
    """A child as giant_bringup starts it: its parameter file, own process group."""
    params = tmp / f"{tag}.yaml"
    write_text(params, params_document(spec))
    cmd = [find_executable(spec.kind.package, spec.kind.executable),
           *spec.ros_args(str(params))]
    return Child(tag, cmd, env, tmp / f"{tag}.log")


def soak(seconds: float, robots: int = ROBOTS, scenario: str = SCENARIO) -> SoakResult:
    """Run episodes back to back until ``seconds`` of wall time have passed (the episode
    under way is finished first; at least MIN_EPISODES)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from giant_sim.episode_status import TOPIC, from_msg
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    dt = shared_params().robot.dt
    pn = open_probe("soak_probe", robots)
    node, probe, spin = pn.node, pn.probe, pn.spin
    env = dict(os.environ, ROS_DOMAIN_ID=str(pn.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    latest: list = [None]
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(DiagnosticArray, TOPIC,
                             lambda m: latest.__setitem__(0, from_msg(m)), qos)
    out = SoakResult()
    t0 = time.monotonic()
    nodes: list[Child] = []
    try:
        # Kept (not a TemporaryDirectory): the node logs are what explains a failed soak.
        with contextlib.nullcontext(tempfile.mkdtemp(prefix="giant_soak_")) as tmp:
            out.log_dir = tmp
            cfg = load_config(overrides={
                "scenario": scenario, "agents": robots, "clock": "realtime",
                "grouping": "per_package", "output_dir": tmp, "render.png": False,
                "render.gif": False})
            period_ns = int(round(dt / cfg.real_time_factor * 1e9))
            nodes = [_child(spec, env, Path(tmp), spec.name)
                     for spec in child_specs(cfg, robots, cfg.seed) if spec.kind.role != SIM]
            for c in nodes:
                c.start()
            k = 0
            while k < MIN_EPISODES or time.monotonic() - t0 < seconds:
                sim = next(s for s in child_specs(cfg, robots, cfg.seed + k)
                           if s.kind.role == SIM)
                sim.parameters["start_paused"] = False   # nobody calls ~/start here
                ep = _episode(k, _child(sim, env, Path(tmp), f"sim_node_{k}"), probe, latest,
                              spin, period_ns, cfg.seed + k, node)
                ep["end_s"] = round(time.monotonic() - t0, 1)
                out.episodes.append(ep)
                for c in nodes:
                    if not c.alive:
                        raise RuntimeError(f"soak: {c.name} exited ({c.returncode}): "
                                           f"{c.log_path.read_text()[-1500:]}")
                    mb = rss_mb(c.pid)
                    if mb is not None:
                        out.rss_mb.setdefault(c.name, []).append(mb)
                k += 1
            stop_children(nodes, cfg.timeouts.stop_sigint_s, cfg.timeouts.stop_sigterm_s)
    except Exception as e:  # noqa: BLE001 - report what was measured up to here
        out.error = f"{type(e).__name__}: {e}"
        stop_children(nodes, 2.0, 1.5)
    finally:
        out.wall_s = time.monotonic() - t0
        pn.close()
    return out


def _episode(k: int, sim: Child, probe: Probe, latest: list, spin, period_ns: int,
             seed: int, node) -> dict:
    """One episode: a fresh sim_node, run until it holds at the end of the episode.

    Besides outcome and latency it records what explains a failed episode: how many scans
    and commands the probe heard, and how many processes published ``/robot_0/scan`` and
    ``/robot_0/cmd_vel`` while it ran (more than one: another run shares the DDS domain).
    """
    latest[0] = None
    probe.clear()
    sim.start()
    try:
        probe.recording = True
        publishers = {"scan": 0, "cmd_vel": 0}
        deadline = time.monotonic() + EPISODE_WALL_S
        while time.monotonic() < deadline:
            spin(0.2)
            for topic in publishers:
                publishers[topic] = max(publishers[topic],
                                        node.count_publishers(f"/{ROBOT_NS}0/{topic}"))
            s = latest[0]
            if s is not None and s.seed == seed and s.held:
                break
            if not sim.alive:
                raise RuntimeError(f"soak: sim_node exited ({sim.returncode}): "
                                   f"{sim.log_path.read_text()[-1500:]}")
        probe.recording = False
        s = latest[0]
        if s is None or s.seed != seed or not s.held:
            raise RuntimeError(f"soak: episode {k} did not end within {EPISODE_WALL_S} s")
    finally:
        probe.recording = False
        stop_children([sim], 2.0, 1.5)
    lat = probe.score(period_ns)
    scans, cmds = probe.counts()
    return {"episode": k, "seed": seed, "sim_time_s": round(s.time, 1),
            "success_rate": float(np.mean(s.status == ARRIVED)),
            "latency_p50_ms": lat["latency_p50_ms"], "latency_p99_ms": lat["latency_p99_ms"],
            "missed_fraction": lat["missed_fraction"],
            "scans_received": scans, "cmds_received": cmds,
            "scan_publishers": publishers["scan"], "cmd_vel_publishers": publishers["cmd_vel"]}

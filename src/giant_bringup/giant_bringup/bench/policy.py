"""``giant_bench policy``: observation building + ONNX inference, one robot and 40 batched.

What is timed is exactly the node's control cycle without ROS (``LocalNavigator``): every
robot's scan is resampled into its history, then one ``step`` builds the batched
observation (running target on the path, neighbour graph, o_z/o_g/o_v), runs the policy
once, and the safety layer limits the commands (local_nav.yaml ``safety``), as in the node.
Inputs come from the simulator: 40 robots of ``random_eval`` with their noisy scans (no
return as +inf, as on the ROS topic), straight-line paths at the public code's 0.35 m
spacing to their goals and ground-truth neighbours. onnxruntime gets one intra-op thread
(the targets are for one core: <= 0.5 ms per robot alone, <= 2 ms for 40 batched).

The shipped ``giant.onnx`` is used when it exists; before training has produced it, a
randomly initialised network of the same architecture is exported to a temporary directory
(same graph, same cost) and ``model`` says so.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
from giant_common.lidar_beams import beam_layout
from giant_common.robot import shared_params
from giant_local_nav.controller import LocalNavigator
from giant_local_nav.models import ModelError, shipped_model
from giant_local_nav.observation import ObservationConfig, disc_neighbours
from giant_local_nav.onnx_policy import OnnxPolicy
from giant_local_nav.params import local_nav_params
from giant_local_nav.safety import SafetyLayer
from giant_local_nav.variants import GIANT
from giant_sim.scenarios import load_scenario
from giant_sim.world import World

ROBOTS = 40
PATH_SPACING_M = 0.35


def _policy(cfg: ObservationConfig, tmp: Path) -> tuple[OnnxPolicy, str]:
    try:
        return OnnxPolicy(shipped_model("giant"), cfg, "giant", threads=1), "shipped giant.onnx"
    except ModelError:
        from giant_experiments.network import (  # torch only when no model is shipped
            ActorCritic,
            export_onnx,
        )

        path = export_onnx(ActorCritic("giant", cfg), tmp / GIANT.model_file)
        return OnnxPolicy(path, cfg, "giant", threads=1), "random-init giant (none shipped yet)"


def _straight_path(start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    steps = max(1, math.ceil(float(np.hypot(*(goal - start))) / PATH_SPACING_M))
    return start + (goal - start) * np.linspace(0.0, 1.0, steps + 1)[:, None]


def _median_ms(fn, repeats: int) -> float:
    for _ in range(max(3, repeats // 10)):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def run() -> dict:
    """Median milliseconds per control cycle: ``single_ms`` (1 robot), ``batch40_ms`` (40)."""
    cfg = ObservationConfig.default()
    sp, lp = shared_params(), local_nav_params()
    world = World(load_scenario("random_eval", agents=ROBOTS, seed=0), seed=0, noise=True)
    for _ in range(5):                                     # move a little: non-trivial history
        world.step(np.tile([0.5, 0.1], (ROBOTS, 1)))
    obs = world.observe()
    scans = np.where(obs.scans >= sp.lidar.range_max, np.inf, obs.scans).astype(np.float32)
    a0, inc, _ = beam_layout(sp.lidar)
    pts, vel, valid = disc_neighbours(obs.poses[None, :, :2], world.world_velocities[None],
                                      sp.robot.radius)
    with tempfile.TemporaryDirectory() as tmp:
        policy, model = _policy(cfg, Path(tmp))
        nav = LocalNavigator(ROBOTS, policy, cfg, "giant",
                             goal_tolerance=sp.episode.goal_tolerance,
                             stale_timeout_s=lp.stale_timeout_s)
        safety = SafetyLayer.from_params(lp, ROBOTS, radius=sp.robot.radius,   # as the node
                                         w_max=cfg.w_max, lidar=cfg.lidar, seed=0)
        for i in range(ROBOTS):
            nav.set_odom(i, obs.poses[i], obs.velocities[i], 0.0)
            nav.set_goal(i, world.goals[i])
            nav.set_plan(i, _straight_path(obs.poses[i, :2], world.goals[i]))
            near = valid[0, i] & (np.hypot(*(pts[0, i] - obs.poses[i, :2]).T) <= cfg.range_max)
            nav.set_neighbours(i, pts[0, i][near], vel[0, i][near], 0.0)

        def cycle(robots: list[int]) -> None:
            for i in robots:
                nav.set_scan(i, scans[i], a0, inc, 0.0, sp.lidar.range_max, 0.0)
            cmds, status = nav.step(robots, 0.0)
            if any(s.value != "ok" for s in status):
                raise RuntimeError(f"benchmark robots not driving: {set(status)}")
            if safety is not None:
                safety.apply(robots, cmds, nav.safety_inputs(robots), 0.0)

        single = _median_ms(lambda: cycle([0]), 400)
        batch = _median_ms(lambda: cycle(list(range(ROBOTS))), 200)
        neighbours = float(np.mean([len(p) for p in nav.points]))
    return {"policy": {"single_ms": round(single, 4), "batch40_ms": round(batch, 4),
                       "batch40_per_robot_ms": round(batch / ROBOTS, 4),
                       "mean_neighbours": round(neighbours, 2), "onnx_threads": 1,
                       "safety": safety is not None,
                       "model": model}}

"""``giant_bench sim``: wall time of the simulator and of the batched trainer worlds.

step_ms_*: one 0.1 s step (physics substeps + every robot's scan) of a 40-robot evaluation
world, median over steps while the robots drive with the built-in controller (controller
time excluded). batch_robot_steps_per_s: 64 worlds x 16 robots of the six training
scenarios stepped and scanned with random commands (BatchWorld).
"""

from __future__ import annotations

import time

import numpy as np
from giant_sim.batch import BatchWorld
from giant_sim.controllers import goal_seeking
from giant_sim.lidar import beam_angles
from giant_sim.scenarios import load_scenario
from giant_sim.world import World

TRAINING = ("random", "circle", "plus", "doorway", "room", "hallway")


def step_ms(name: str, agents: int = 40, steps: int = 300, seed: int = 0) -> float:
    """Median ms per step (physics + all scans) while the robots drive."""
    world = World(load_scenario(name, agents=agents, seed=seed))
    angles = beam_angles(world.params.lidar)
    scans = world.scan()
    times = []
    for _ in range(steps):
        cmds = goal_seeking(world.poses, world.goals, scans, angles, world.params.robot)
        t = time.perf_counter()
        world.step(cmds)
        scans = world.scan()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


def batch_rate(worlds: int = 64, robots: int = 16, steps: int = 30, seed: int = 0) -> float:
    """Robot-steps per second of BatchWorld (step + scan)."""
    scs = [load_scenario(TRAINING[i % len(TRAINING)], agents=robots, seed=seed + i)
           for i in range(worlds)]
    bw = BatchWorld(scs)
    rng = np.random.default_rng(seed)
    cmds = np.stack([rng.uniform(0, 1, (steps, worlds, robots)),
                     rng.uniform(-1, 1, (steps, worlds, robots))], axis=-1)
    bw.step(cmds[0])
    bw.scan()
    t = time.perf_counter()
    for k in range(steps):
        bw.step(cmds[k])
        bw.scan()
    return worlds * robots * steps / (time.perf_counter() - t)


def run() -> dict:
    return {"sim": {
        "step_ms_40_circle": round(step_ms("circle_eval"), 4),
        "step_ms_40_random": round(step_ms("random_eval"), 4),
        "batch_robot_steps_per_s": round(batch_rate(), 1),
    }}

"""``giant_bench train``: training throughput on this machine, in robot-steps per second.

collect: the policy drives ``env.worlds`` worlds (simulation, observations, actor and critic
forward passes) for one rollout. end_to_end: the same rollout plus the PPO update with the
paper's 10 epochs. Robot-steps count robots that acted (finished robots waiting for their
world to restart are not counted).

``update_mflop_per_robot_step`` is the arithmetic behind the end-to-end figure: FLOPs of one
forward and backward pass of actor and critic per sample (``torch.utils.flop_counter``)
times the PPO epochs; ``update_gflop_per_s`` is what the update achieved. A target rate
needs ``rate x update_mflop_per_robot_step`` MFLOP/s for the update alone.
``update_matmul_bound``: the same minibatch's matrix products timed alone
(``matmul_bound``), i.e. the most robot-steps/s any implementation of this network and
recipe could reach on this machine, even with free collection.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from giant_experiments.training.config import load_train_config
from giant_experiments.training.ppo import gae, ppo_update
from giant_experiments.training.train import Trainer, pick_device

from giant_bringup.bench.matmul_bound import matmul_bound


def update_flops_per_sample(model, obs: dict[str, torch.Tensor]) -> float:
    """FLOPs of one forward + backward pass of actor and critic, per sample of ``obs``."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        model.critic(obs).sum().backward()
        model.actor(obs).sum().backward()
    model.zero_grad(set_to_none=True)
    return counter.get_total_flops() / len(next(iter(obs.values())))


def run(rollouts: int = 2) -> dict:
    cfg = load_train_config()
    torch.set_num_threads(cfg.threads)
    trainer = Trainer(cfg, out=None, device=pick_device(cfg.device))
    trainer.collect(4)  # warm-up: imports, first allocations
    p = cfg.ppo
    collect_s = update_s = 0.0
    steps = 0
    for _ in range(rollouts):
        t0 = time.perf_counter()
        ro = trainer.collect(p.rollout_steps)
        t1 = time.perf_counter()
        adv, ret = gae(ro.rewards, ro.values, ro.last_values, ro.alive, ro.terminal,
                       ro.truncated, ro.bootstrap, p.gamma, p.gae_lambda)
        samples = ro.flat_alive(adv, ret)
        ppo_update(trainer.model, trainer.opt_actor, trainer.opt_critic,
                   samples, p, np.random.default_rng(0), trainer.device)
        t2 = time.perf_counter()
        collect_s += t1 - t0
        update_s += t2 - t1
        steps += int(ro.alive.sum())
    obs = {k[4:]: torch.as_tensor(v[:256], device=trainer.device)
           for k, v in samples.items() if k.startswith("obs.")}
    mflop = update_flops_per_sample(trainer.model, obs) * p.epochs / 1e6
    full = {k[4:]: torch.as_tensor(v[:p.minibatch], device="cpu")
            for k, v in samples.items() if k.startswith("obs.")}
    bound = matmul_bound(trainer.model.cpu(), full, p.epochs)
    return {"train": {
        "collect_robot_steps_per_s": round(steps / collect_s, 1),
        "end_to_end_robot_steps_per_s": round(steps / (collect_s + update_s), 1),
        "worlds": cfg.env.worlds, "robot_slots": cfg.env.worlds * cfg.env.max_robots,
        "ppo_epochs": p.epochs, "device": str(trainer.device), "threads": cfg.threads,
        "update_mflop_per_robot_step": round(mflop, 1),
        "update_gflop_per_s": round(steps * mflop / 1e3 / update_s, 1),
        "update_robot_steps_per_s": round(steps / update_s, 1),
        "update_matmul_bound": bound,
    }}

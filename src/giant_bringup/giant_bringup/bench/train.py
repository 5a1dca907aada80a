"""``giant_bench train``: training throughput of both recipes on this machine, in robot-steps/s.

The shipped recipe (``config/train.yaml``: DAgger warm start, then a lighter PPO) and the
paper's (``config/train_paper.yaml``, Table I: PPO from scratch, 10 epochs) are measured in
the same run, their rounds interleaved (shipped stage, paper stage, shipped stage, ...) so
that other load on the machine slows both alike. Each recipe gets its own ``Trainer``; after
one warm-up round per stage, ``GIANT_BENCH_TRAIN_ROUNDS`` rounds (default 2) of each stage
the recipe has are timed with the trainer's own ``bc_round`` / ``ppo_round``:

- ``bc``: one DAgger round (expert labels, mixed driving, the replay update), at the middle of
  the stage (the expert's share of driving half-way between ``beta_start`` and ``beta_end``).
- ``ppo``: one rollout plus the PPO update with the actor (past the value-only warm-up), the
  exploration noise set as a run that reaches PPO sets it (``init_log_std`` after a warm
  start; the network's own otherwise). ``collect`` / ``update`` split its time.

Robot-steps count robots that acted (finished robots waiting for their world to restart are
not counted). Both recipes' actors drive with the same trained weights, the actor of the
giant_train checkpoint named by ``GIANT_BENCH_TRAIN_ACTOR`` (default
``results/train/r6/giant/checkpoint.pt``, the shipped recipe's run; ``none``: the networks as
initialised). Why: robots of an untrained actor crash within a few steps, so their worlds
restart, and plan A* paths for every robot, far more often than in training after the warm
start, and the cost per robot-step would be mostly restarts. The paper recipe's own run
drives untrained for hours, with those restarts, so giving it the trained actor can only
flatter its rate: the ratio is conservative.

``end_to_end_robot_steps_per_s`` of a recipe = robot-steps of its whole budget / the wall
time they take at the measured stage rates: first ``bc.robot_steps`` of DAgger at the ``bc``
rate, then PPO at the ``ppo`` rate until the wall-clock cap ``max_wall_h`` (counted from the
start, BC included) or ``ppo.robot_steps``, whichever comes first (``max_wall_h = 0``: the
robot-step budgets alone). ``ratio_vs_paper_recipe`` = shipped / paper end-to-end, against
``target_ratio``.

Per recipe, ``update_mflop_per_robot_step`` is the arithmetic behind its PPO update: FLOPs of
one forward and backward pass of its actor and critic per sample (``torch.utils.flop_counter``)
times its PPO epochs; ``update_gflop_per_s`` is what the update achieved. A target rate needs
``rate x update_mflop_per_robot_step`` MFLOP/s for the update alone. ``update_matmul_bound``:
the same minibatch's matrix products timed alone (``matmul_bound``), i.e. the most
robot-steps/s any implementation of this network and recipe could reach on this machine, even
with free collection; its bfloat16 timings only where the CPU has bfloat16 arithmetic (AMX or
AVX-512 BF16; elsewhere bfloat16 is emulated and would take minutes to time). Training itself
runs in the networks' dtype, reported as ``dtype``.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from itertools import chain, zip_longest
from pathlib import Path

import numpy as np
import torch
from giant_common.provenance import CPUINFO
from giant_experiments.training.config import TrainConfig, load_train_config
from giant_experiments.training.train import Trainer, pick_device

from giant_bringup.bench.eval import _env_int
from giant_bringup.bench.matmul_bound import matmul_bound
from giant_common.config import config_dir

RECIPES = {"shipped": "train.yaml", "paper": "train_paper.yaml"}
"""Recipe name -> its file in the config directory; the last one is the ratio's anchor."""
TARGET_RATIO = 4.0   # issue 21: the shipped recipe >= 4x the paper recipe's end-to-end rate
ROUNDS_ENV = "GIANT_BENCH_TRAIN_ROUNDS"
ACTOR_ENV = "GIANT_BENCH_TRAIN_ACTOR"
DEFAULT_ACTOR = Path("results/train/r6/giant/checkpoint.pt")
BF16_FLAGS = ("amx_bf16", "avx512_bf16")
DTYPE_NAMES = {torch.float32: "fp32", torch.bfloat16: "bf16", torch.float16: "fp16",
               torch.float64: "fp64"}


def update_flops_per_sample(model, obs: dict[str, torch.Tensor]) -> float:
    """FLOPs of one forward + backward pass of actor and critic, per sample of ``obs``."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        model.critic(obs).sum().backward()
        model.actor(obs).sum().backward()
    model.zero_grad(set_to_none=True)
    return counter.get_total_flops() / len(next(iter(obs.values())))


def bf16_flags(path: Path = CPUINFO) -> dict[str, bool | None]:
    """Which of the CPU features that make bfloat16 arithmetic fast the first processor has
    (None each where ``/proc/cpuinfo`` cannot be read: unknown, not absent)."""
    try:
        lines = path.read_text().splitlines()
    except OSError:
        lines = []
    for line in lines:
        key, _, value = line.partition(":")
        if key.strip() == "flags":
            flags = set(value.split())
            return {f: f in flags for f in BF16_FLAGS}
    return {f: None for f in BF16_FLAGS}


def end_to_end(bc_rate: float | None, ppo_rate: float, bc_robot_steps: float,
               ppo_robot_steps: float, max_wall_h: float) -> dict[str, float | None]:
    """Robot-steps, wall hours and rate of a whole recipe at the given stage rates.

    DAgger first (``bc_robot_steps`` at ``bc_rate``; cut short if it alone reaches the
    cap), then PPO until ``ppo_robot_steps`` or the cap ``max_wall_h`` (0 = no cap).
    """
    cap_s = max_wall_h * 3600.0 if max_wall_h > 0 else math.inf
    bc_s = min(bc_robot_steps / bc_rate, cap_s) if bc_robot_steps > 0 else 0.0
    ppo_s = min(ppo_robot_steps / ppo_rate, cap_s - bc_s)
    bc_steps = bc_s * bc_rate if bc_robot_steps > 0 else 0.0
    ppo_steps = ppo_s * ppo_rate
    wall_s = bc_s + ppo_s
    return {"bc_robot_steps": round(bc_steps), "ppo_robot_steps": round(ppo_steps),
            "wall_h": round(wall_s / 3600.0, 4),
            "robot_steps_per_s": (round((bc_steps + ppo_steps) / wall_s, 1) if wall_s > 0
                                  else None)}


@dataclass
class StageTime:
    """Robot-steps and seconds of the timed rounds of one stage."""

    rounds: int = 0
    robot_steps: int = 0
    seconds: float = 0.0
    collect_s: float = 0.0

    @property
    def rate(self) -> float:
        return self.robot_steps / self.seconds


@dataclass
class Recipe:
    """One recipe's trainer and what has been timed of it."""

    name: str
    cfg: TrainConfig
    trainer: Trainer
    stages: list[str]
    times: dict[str, StageTime] = field(default_factory=dict)
    collect_s: float = 0.0
    last_rollout: object = None

    @classmethod
    def build(cls, name: str, cfg: TrainConfig,
              actor: dict[str, torch.Tensor] | None = None) -> Recipe:
        torch.set_num_threads(cfg.threads)
        trainer = Trainer(cfg, out=None, device=pick_device(cfg.device))
        if actor is not None:
            trainer.model.actor.load_state_dict(actor)
        stages = (["bc"] if cfg.bc.robot_steps > 0 else []) + ["ppo"]
        recipe = cls(name, cfg, trainer, stages, {s: StageTime() for s in stages})
        inner = trainer.collect

        def timed_collect(steps: int):
            # the PPO round's own rollout, timed to split collection from the update
            t0 = time.perf_counter()
            recipe.last_rollout = inner(steps)
            recipe.collect_s += time.perf_counter() - t0
            return recipe.last_rollout

        trainer.collect = timed_collect
        return recipe

    def round(self, stage: str) -> tuple[int, float]:
        """Run one round of ``stage``; its robot-steps and seconds."""
        torch.set_num_threads(self.cfg.threads)
        tr, bc = self.trainer, self.cfg.bc
        self.collect_s = 0.0
        t0 = time.perf_counter()
        if stage == "bc":
            tr.state["bc_steps"] = bc.robot_steps / 2     # mid-stage: the average beta
            row = tr.bc_round()
        else:
            tr.state["bc_steps"] = bc.robot_steps         # the BC stage is over
            row = tr.ppo_round()
        return int(row["robot_steps"]), time.perf_counter() - t0

    def warm_up(self, stage: str) -> None:
        """One untimed round (imports, first allocations). The first PPO round is the
        trainer's first PPO update, which sets the exploration noise as a real run does;
        the timed ones come after the value-only warm-up, so they update the actor."""
        self.round(stage)
        if stage == "ppo":
            st = self.trainer.state
            st["ppo_updates"] = max(st["ppo_updates"], self.cfg.ppo.critic_warmup_updates)

    def timed(self, stage: str) -> None:
        steps, seconds = self.round(stage)
        t = self.times[stage]
        t.rounds += 1
        t.robot_steps += steps
        t.seconds += seconds
        t.collect_s += self.collect_s

    def report(self, bf16: bool) -> dict:
        cfg, p, tr = self.cfg, self.cfg.ppo, self.trainer
        stages = {}
        for name, t in self.times.items():
            stages[name] = {"rounds": t.rounds, "robot_steps": t.robot_steps,
                            "seconds": round(t.seconds, 4),
                            "robot_steps_per_s": round(t.rate, 1)}
        ppo = self.times["ppo"]
        update_s = ppo.seconds - ppo.collect_s
        stages["ppo"].update(
            collect_robot_steps_per_s=round(ppo.robot_steps / ppo.collect_s, 1),
            update_robot_steps_per_s=round(ppo.robot_steps / update_s, 1))
        bc_rate = self.times["bc"].rate if "bc" in self.times else None
        e2e = end_to_end(bc_rate, ppo.rate, cfg.bc.robot_steps, p.robot_steps, cfg.max_wall_h)
        ro = self.last_rollout
        zeros = np.zeros_like(ro.rewards)
        samples = {k[4:]: v for k, v in ro.flat_alive(zeros, zeros).items()
                   if k.startswith("obs.")}
        obs = {k: torch.as_tensor(v[:256], device=tr.device) for k, v in samples.items()}
        mflop = update_flops_per_sample(tr.model, obs) * p.epochs / 1e6
        full = {k: torch.as_tensor(v[:p.minibatch]) for k, v in samples.items()}
        torch.set_num_threads(cfg.threads)
        return {
            "config": RECIPES[self.name], "worlds": cfg.env.worlds,
            "robot_slots": cfg.env.worlds * cfg.env.max_robots, "ppo_epochs": p.epochs,
            "ppo_rollout_steps": p.rollout_steps, "ppo_minibatch": p.minibatch,
            "critic_scale": p.critic_scale,
            "budget": {"bc_robot_steps": cfg.bc.robot_steps, "ppo_robot_steps": p.robot_steps,
                       "max_wall_h": cfg.max_wall_h},
            "stages": stages,
            "end_to_end": e2e,
            "end_to_end_robot_steps_per_s": e2e["robot_steps_per_s"],
            "device": str(tr.device), "threads": cfg.threads,
            "dtype": DTYPE_NAMES.get(next(tr.model.parameters()).dtype, "other"),
            "update_mflop_per_robot_step": round(mflop, 1),
            "update_gflop_per_s": round(ppo.robot_steps * mflop / 1e3 / update_s, 1),
            "update_matmul_bound": matmul_bound(tr.model.cpu(), full, p.epochs, bf16=bf16),
        }


def trained_actor(spec: str | None = None) -> tuple[dict[str, torch.Tensor] | None, str]:
    """The actor weights both recipes drive with, and what they are: from the checkpoint
    ``spec`` (default ``GIANT_BENCH_TRAIN_ACTOR`` or ``DEFAULT_ACTOR``; ``none``: none).
    A default checkpoint that is absent means untrained networks; a named one that is absent
    or unreadable is an error naming it."""

    from giant_experiments.training.checkpoint import load_checkpoint

    named = spec if spec is not None else os.environ.get(ACTOR_ENV)
    if named is not None and named.strip().lower() == "none":
        return None, "untrained (as initialised)"
    path = Path(named) if named else DEFAULT_ACTOR
    if named is None and not path.exists():
        return None, f"untrained (no {path})"
    try:
        model = load_checkpoint(path)["model"]
    except Exception as e:  # noqa: BLE001 - reported with the variable's name
        raise ValueError(f"{ACTOR_ENV}={path}: not a readable giant_train checkpoint ({e}); "
                         "accepted: a checkpoint.pt path or 'none'") from e
    actor = {k[len("actor."):]: v for k, v in model.items() if k.startswith("actor.")}
    return actor, str(path)


def recipe_configs() -> dict[str, TrainConfig]:
    return {name: load_train_config(config_dir() / f) for name, f in RECIPES.items()}


def run(configs: dict[str, TrainConfig] | None = None, rounds: int | None = None) -> dict:
    """The section: ``configs`` (default: the recipe files) by recipe name, ``rounds``
    (default: ``GIANT_BENCH_TRAIN_ROUNDS`` or 2) timed rounds per stage."""
    configs = recipe_configs() if configs is None else configs
    if rounds is None:
        rounds = _env_int(ROUNDS_ENV, 2)
    if rounds < 1:
        raise ValueError(f"{ROUNDS_ENV} must be an integer >= 1, got {rounds}")
    flags = bf16_flags()
    bf16 = any(flags.values())
    actor, actor_source = trained_actor()
    recipes = [Recipe.build(name, cfg, actor) for name, cfg in configs.items()]
    # shipped bc, paper ppo, shipped ppo: each recipe's stages in turn, alternating recipes
    order = [x for x in chain.from_iterable(zip_longest(*[[(r, s) for s in r.stages]
                                                          for r in recipes])) if x]
    for recipe, stage in order:
        recipe.warm_up(stage)
    for _ in range(rounds):
        for recipe, stage in order:
            recipe.timed(stage)
    reports = {r.name: r.report(bf16) for r in recipes}
    shipped, paper = (reports[n]["end_to_end_robot_steps_per_s"] for n in RECIPES)
    return {"train": {
        "ratio_vs_paper_recipe": (round(shipped / paper, 4) if shipped and paper else None),
        "target_ratio": TARGET_RATIO,
        "rounds_per_stage": rounds,
        "actor": actor_source,
        "bf16": {**{f"cpu_{f}": v for f, v in flags.items()}, "available": bf16},
        "dtype": reports[next(iter(RECIPES))]["dtype"],
        "recipes": reports,
    }}

"""``giant_train``: behaviour-cloning warm start, then PPO, on many simulated worlds.

Stages (``config/train.yaml``):

1. ``bc`` -- DAgger warm start (ours, for sample efficiency on two CPU cores): the worlds are
   driven by a mix of a privileged expert (the built-in potential-field controller following
   the running target with the true pose) and the current policy; every visited state is
   labelled with the expert's action and the actor's mean regresses onto the labels. The
   expert's share of executed actions decays from ``beta_start`` to ``beta_end``.
2. ``ppo`` -- the paper's PPO (Table I) from the warm-started actor, after a few value-only
   updates so the critic starts from the policy's returns instead of noise.

The variant picks the task (``tasks``): what the worlds sense, the observation, the reward
and the network. ``--variant drl_nav`` trains the DRL-Nav baseline (Long et al. 2018) with
the same stages and hyperparameters; its task reads ``config/drl_nav.yaml`` and the result
is ``drl_nav.onnx``.

Every ``checkpoint_every`` updates and on Ctrl-C the full state (networks, optimisers,
counters, the environment and its random generators) is saved atomically to
``<output_dir>/checkpoint.pt``; ``--resume`` continues from it. A CSV log, PNG learning
curves and, at the end, the exported ONNX model with its model card are written next to it.
Each run (a start or a resume) appends its provenance stamp (CPU, date, commit, command) to
``<output_dir>/provenance.jsonl``, since the log's wall times and steps/s depend on the
machine, and a model trained across resumes may span several commits.

Checkpoint selection on the development split (``snapshot_every_s > 0``): each time the
training wall time passes the next multiple of ``snapshot_every_s``, and once when training
ends, the actor is exported and scored on the dev suite (``dev_suite``,
``config/dev_suite.yaml``; development seeds only, issue 20's rule). The evaluation's time
is kept out of ``wall_s`` (``eval_s`` instead), so the curve's hours are training hours;
``max_wall_h`` caps their sum (``spent_s``).
Each evaluation appends a row to ``<output_dir>/dev_curve.csv`` (``giant_curve`` plots and
compares runs); the best-scoring snapshot is kept as ``best.onnx`` with ``best.json`` and
every other snapshot file is deleted. The bookkeeping, and the suite itself, live in the
checkpointed state, so they survive ``--resume``. The shipped model is the best snapshot, not
the last update: the last one is one noisy PPO iterate, and nothing but a held-out score
says which is better.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import dataclasses
import hashlib
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np
import torch
from giant_common.atomic import write_bytes, write_figure, write_json, write_text
from giant_common.provenance import stamp

from giant_common.config import ConfigError
from giant_experiments.network import as_tensors, export_onnx
from giant_experiments.training import curve, dev_suite
from giant_experiments.training.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from giant_experiments.training.config import (
    TRAIN_VARIANTS,
    TrainConfig,
    from_dict,
    load_train_config,
)
from giant_experiments.training.env import VecNavEnv
from giant_experiments.training.ppo import (
    ReplayBuffer,
    Rollout,
    bc_replay_update,
    bc_update,
    gae,
    ppo_update,
)
from giant_experiments.training.tasks import Task

CSV_FIELDS = ["update", "stage", "robot_steps", "wall_s", "steps_per_s", "reward_per_step",
              "episodes", "success", "collision", "timeout", "return", "bc_loss",
              "actor_loss", "critic_loss", "approx_kl", "clip_frac", "action_std"]
SCENARIO_LOG = "scenario_log.csv"
SCENARIO_FIELDS = ["update", "robot_steps", "scenario", "episodes", "success", "collision",
                   "timeout", "recent_success", "weight"]
"""Per training scenario, every ``checkpoint_every`` updates: the robot-episodes that ended
since the last row and their outcomes, and the curriculum's success average and draw weight
(where the policy still fails, and where the worlds were sent)."""


def retain_freed_memory() -> bool:
    """Let glibc keep freed memory in the process instead of returning it to the OS.

    A minibatch's activations are large (DRL-Nav: 4096 x 32 x 255 floats = 134 MB for one
    convolution); glibc serves every block over 32 MB with a fresh mmap and unmaps it when
    freed, so each gradient step page-faults all of it in again (in DRL-Nav's PPO stage as
    much system time as compute). Results are identical; the price is an RSS that stays at
    its peak. Returns False (and changes nothing) where libc has no ``mallopt``.
    """
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_max = -1, -4          # glibc's malloc.h constants
    return bool(mallopt(m_mmap_max, 0)) and bool(mallopt(m_trim_threshold, 2 ** 31 - 1))


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


class Trainer:
    """Owns the environment, the networks and the loop; ``run`` trains to the budgets."""

    def __init__(self, cfg: TrainConfig, out: Path, device: torch.device,
                 task: Task | None = None, suite: dev_suite.DevSuite | None = None) -> None:
        self.cfg, self.out, self.device = cfg, out, device
        self.suite = suite          # the dev suite; config/dev_suite.yaml when first needed
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.env = VecNavEnv(cfg, seed=cfg.seed, task=task)
        self.model = self.env.task.build_model().to(device)
        self.opt_actor = torch.optim.Adam(self.model.actor.parameters(), lr=cfg.ppo.lr_actor)
        self.opt_critic = torch.optim.Adam(self.model.critic.parameters(), lr=cfg.ppo.lr_critic)
        self.opt_bc = torch.optim.Adam(self.model.actor.parameters(), lr=cfg.bc.lr)
        self.state: dict[str, Any] = {"update": 0, "bc_steps": 0, "ppo_steps": 0,
                                      "ppo_updates": 0, "wall_s": 0.0}
        self._snapshot_defaults()
        self.interrupted = False
        self._eval_pid = os.getpid()
        self.bc_buffer: ReplayBuffer | None = None   # not checkpointed (hundreds of MB)
        self.scenario_counts: dict[str, list[int]] = {}  # since the last scenario_log row
        self.scenario_pending = False                    # updates since the last row

    # ------------------------------------------------------------------ persistence
    def checkpoint_payload(self) -> dict[str, Any]:
        payload = {"config": self.cfg.to_dict(), "state": dict(self.state),
                   "model": self.model.state_dict(), "opt_actor": self.opt_actor.state_dict(),
                   "opt_critic": self.opt_critic.state_dict(),
                   "rng": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                   "env": self.env}
        if self.state["bc_steps"] < self.cfg.bc.robot_steps:   # never used after the BC stage
            payload["opt_bc"] = self.opt_bc.state_dict()
        return payload

    def save(self) -> Path:
        return save_checkpoint(self.out / "checkpoint.pt", self.checkpoint_payload())

    def restore(self, payload: dict[str, Any]) -> None:
        self.state = dict(payload["state"])
        self.model.load_state_dict(payload["model"])
        self.opt_actor.load_state_dict(payload["opt_actor"])
        self.opt_critic.load_state_dict(payload["opt_critic"])
        if "opt_bc" in payload:
            self.opt_bc.load_state_dict(payload["opt_bc"])
        self.rng.bit_generator.state = payload["rng"]
        torch.set_rng_state(payload["torch_rng"])
        self.env = payload["env"]
        self._snapshot_defaults()

    def _snapshot_defaults(self) -> None:
        """The dev-snapshot bookkeeping (absent from checkpoints written before it)."""
        st = self.state
        st.setdefault("eval_s", 0.0)             # dev-suite evaluation time, not in wall_s
        st.setdefault("next_snapshot_s", None)   # training wall time of the next snapshot
        st.setdefault("last_snapshot_update", None)
        st.setdefault("dev_curve", [])           # the rows of dev_curve.csv
        st.setdefault("best", None)              # best.json: the best-scoring snapshot

    # ------------------------------------------------------------------ one update
    @torch.no_grad()
    def policy(self, obs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sampled actions, their log-probabilities and the critic's values."""
        t = as_tensors(obs, self.device)
        dist, value = self.model(t)
        a = dist.sample()
        return (a.cpu().numpy(), dist.log_prob(a).sum(-1).cpu().numpy(),
                value.cpu().numpy())

    @torch.no_grad()
    def value(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.model.critic(as_tensors(obs, self.device)).cpu().numpy()

    def collect(self, steps: int) -> Rollout:
        with self.collect_threads():
            return self._collect(steps)

    @contextlib.contextmanager
    def collect_threads(self) -> Iterator[None]:
        """Torch threads while the worlds are stepped: ``collect_threads`` (one by default).
        The forward passes there are small batches between numpy work, where intra-op
        threads cost more in hand-offs than they give; the updates use ``threads``."""
        before = torch.get_num_threads()
        torch.set_num_threads(self.cfg.collect_threads)
        try:
            yield
        finally:
            torch.set_num_threads(before)

    def _collect(self, steps: int) -> Rollout:
        env = self.env
        B = env.W * env.N
        buf = {k: np.zeros((steps,) + v.shape, v.dtype) for k, v in env.obs.items()}
        actions = np.zeros((steps, B, 2), np.float32)
        logp, values, rewards, boot = (np.zeros((steps, B), np.float32) for _ in range(4))
        alive, terminal, truncated = (np.zeros((steps, B), bool) for _ in range(3))
        for t in range(steps):
            for k, v in env.obs.items():
                buf[k][t] = v
            alive[t] = env.alive
            # only the slots that act: worlds hold fewer robots than slots (plus: 4-8 of 24)
            # and finished robots wait for their world to restart; the rest stay zero
            idx = np.flatnonzero(alive[t])
            if len(idx):
                actions[t, idx], logp[t, idx], values[t, idx] = self.policy(
                    {k: v[idx] for k, v in env.obs.items()})
            s = env.step(actions[t])
            rewards[t], terminal[t], truncated[t] = s.reward, s.terminal, s.truncated
            if s.final_obs is not None:
                boot[t, s.final_idx] = self.value(s.final_obs)
        return Rollout(buf, actions, logp, values, rewards, alive, terminal, truncated, boot,
                       self.value(env.obs))

    def bc_round(self) -> dict[str, float]:
        bc = self.cfg.bc
        frac = min(1.0, self.state["bc_steps"] / max(bc.robot_steps, 1.0))
        beta = bc.beta_start + (bc.beta_end - bc.beta_start) * frac
        obs_list, labels, n_alive = [], [], 0
        with self.collect_threads():
            for _ in range(bc.rollout_steps):
                n_alive += self._bc_step(beta, obs_list, labels)
        obs = {k: np.concatenate([o[k] for o in obs_list]) for k in obs_list[0]}
        y = np.concatenate(labels)
        if bc.buffer_size > 0:
            # DAgger aggregates: train on minibatches drawn from everything collected so far
            # (up to buffer_size), the same number of gradient steps as epochs over new data.
            if self.bc_buffer is None:
                self.bc_buffer = ReplayBuffer(bc.buffer_size, obs, y)
            self.bc_buffer.add(obs, y)
            steps = max(1, int(round(bc.epochs * len(y) / bc.minibatch)))
            loss = bc_replay_update(self.model, self.opt_bc, self.bc_buffer, steps,
                                    bc.minibatch, self.rng, self.device)
        else:
            loss = bc_update(self.model, self.opt_bc, obs, y, bc.epochs, bc.minibatch,
                             self.rng, self.device)
        self.state["bc_steps"] += n_alive
        return {"stage": "bc", "robot_steps": n_alive, "bc_loss": loss,
                "reward_per_step": float("nan")}

    def _bc_step(self, beta: float, obs_list: list, labels: list) -> int:
        """One DAgger step of every world: label every alive slot with the expert, execute
        the expert's action with probability ``beta`` (else the actor's); returns the alive
        count."""
        env = self.env
        alive = env.alive
        expert = env.expert_actions()
        mine = np.zeros_like(expert)               # the actor drives the alive slots only
        idx = np.flatnonzero(alive)
        if len(idx):
            with torch.no_grad():
                mine[idx] = self.model.actor(as_tensors({k: v[idx] for k, v in
                                                         env.obs.items()},
                                                        self.device)).cpu().numpy()
        use_expert = self.rng.random(len(expert)) < beta
        obs_list.append({k: v[alive] for k, v in env.obs.items()})
        labels.append(expert[alive].astype(np.float32))
        env.step(np.where(use_expert[:, None], expert, mine))
        return int(alive.sum())

    def ppo_round(self) -> dict[str, float]:
        p = self.cfg.ppo
        if self.state["ppo_updates"] == 0 and self.state["bc_steps"] > 0:
            # Exploration noise of the warm-started policy: the BC actor's mean is already a
            # driver, and the initial std (0.37) would make it crash half its episodes.
            with torch.no_grad():
                self.model.actor.log_std.fill_(p.init_log_std)
        ro = self.collect(p.rollout_steps)
        adv, ret = gae(ro.rewards, ro.values, ro.last_values, ro.alive, ro.terminal,
                       ro.truncated, ro.bootstrap, p.gamma, p.gae_lambda)
        data = ro.flat_alive(adv, ret)
        warm = self.state["ppo_updates"] >= p.critic_warmup_updates
        scale = self.lr_scale()
        for opt, lr in ((self.opt_actor, p.lr_actor), (self.opt_critic, p.lr_critic)):
            for group in opt.param_groups:
                group["lr"] = lr * scale
        stats = ppo_update(self.model, self.opt_actor, self.opt_critic, data, p, self.rng,
                           self.device, actor=warm)
        n = int(ro.alive.sum())
        self.state["ppo_steps"] += n
        self.state["ppo_updates"] += 1
        return {"stage": "ppo" if warm else "critic", "robot_steps": n,
                "reward_per_step": float(ro.rewards[ro.alive].mean()) if n else float("nan"),
                **stats}

    def lr_scale(self) -> float:
        """The learning rates' factor for the next PPO update: 1 without ``ppo.anneal_lr``,
        else 1 - the budget's spent fraction (the wall-clock cap's or the PPO robot-step
        budget's, whichever is further), so that late updates, when the policy is nearly
        done, move it less and one bad step cannot undo hours of training."""
        p, st = self.cfg.ppo, self.state
        if not p.anneal_lr:
            return 1.0
        frac = st["ppo_steps"] / p.robot_steps if p.robot_steps > 0 else 0.0
        if self.cfg.max_wall_h > 0:
            frac = max(frac, spent_s(st) / (self.cfg.max_wall_h * 3600.0))
        return max(0.0, 1.0 - frac)

    def done(self) -> bool:
        """The PPO budget is spent, or the wall-clock cap (``max_wall_h``) is reached, with
        room left for the final snapshot's evaluation (as long as the last one took), so
        that the whole command stays within the cap."""
        return (self.state["ppo_steps"] >= self.cfg.ppo.robot_steps
                or wall_cap_reached(self.cfg, self.state))

    def step(self) -> dict[str, Any]:
        t0 = time.perf_counter()
        row = (self.bc_round() if self.state["bc_steps"] < self.cfg.bc.robot_steps
               else self.ppo_round())
        dt = time.perf_counter() - t0
        self.state["update"] += 1
        self.state["wall_s"] += dt
        stats = self.env.pop_stats()
        self.scenario_pending = True
        for name, counts in stats.by_scenario.items():
            total = self.scenario_counts.setdefault(name, [0, 0, 0])
            for i, c in enumerate(counts):
                total[i] += c
        st = stats.rates()
        row.update(update=self.state["update"], wall_s=round(self.state["wall_s"], 2),
                   steps_per_s=round(row["robot_steps"] / dt, 1), episodes=st["episodes"],
                   success=st["success"], collision=st["collision"], timeout=st["timeout"],
                   action_std=self.model.actor.log_std.exp().mean().item())
        row["return"] = st["return"]
        row["robot_steps"] = self.state["bc_steps"] + self.state["ppo_steps"]
        return row

    # ------------------------------------------------------------------ dev snapshots
    @property
    def snapshots_on(self) -> bool:
        return self.cfg.snapshot_every_s > 0

    def _stage(self) -> str:
        """The stage of the last update (``step``'s ``stage``)."""
        k = self.state["ppo_updates"]
        if k == 0:
            return "bc" if self.state["bc_steps"] > 0 else "init"
        return "ppo" if k > self.cfg.ppo.critic_warmup_updates else "critic"

    def run_suite(self) -> dev_suite.DevSuite:
        """The run's dev suite: the one its first snapshot was scored on (kept in the state,
        so that a resume never changes the curve's or the selection's episodes half-way),
        else the one given, else ``config/dev_suite.yaml``."""
        stored = self.state.get("dev_suite")
        if stored is not None:
            return dev_suite.DevSuite(**stored)
        suite = self.suite or dev_suite.load_dev_suite()
        self.state["dev_suite"] = dataclasses.asdict(suite)
        return suite

    def snapshot_due(self) -> bool:
        """The training wall time passed the next multiple of ``snapshot_every_s``, or
        training is done and its last update has no snapshot yet."""
        if not self.snapshots_on:
            return False
        st, every = self.state, self.cfg.snapshot_every_s
        if st["next_snapshot_s"] is None:
            st["next_snapshot_s"] = every * (math.floor(st["wall_s"] / every) + 1)
        return (st["wall_s"] >= st["next_snapshot_s"]
                or (self.done() and st["last_snapshot_update"] != st["update"]))

    def snapshot(self) -> dict | None:
        """Export the actor, score it on the dev suite, record the row and keep the best
        (then save the checkpoint, so that the bookkeeping and the files agree). Returns the
        evaluation, or None when a Ctrl-C abandoned it: it stays due and runs again on
        ``--resume``, at the update the checkpoint holds."""
        st, u = self.state, int(self.state["update"])
        self.suite = self.run_suite()
        path = self.out / "snapshots" / f"u{u}.onnx"
        export_onnx(copy.deepcopy(self.model.actor).cpu(), path)
        t0 = time.perf_counter()
        main = threading.current_thread() is threading.main_thread()
        self._eval_pid = os.getpid()
        previous = signal.signal(signal.SIGINT, self._abort_evaluation) if main else None
        try:
            result = dev_suite.evaluate(path, self.cfg.variant, self.suite)
        except (KeyboardInterrupt, BrokenProcessPool) as e:
            # the pool's workers share the terminal's Ctrl-C: a KeyboardInterrupt comes back
            # from them, or the pool breaks; a pool broken otherwise is a real failure
            if isinstance(e, BrokenProcessPool) and not self.interrupted:
                raise
            self.interrupted = True
            path.unlink(missing_ok=True)
            self.settle_snapshots()
            return None
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
            st["eval_s"] += time.perf_counter() - t0
        o = result["overall"]
        row = {"update": u, "stage": self._stage(),
               "robot_steps": int(st["bc_steps"] + st["ppo_steps"]),
               "wall_h": round(st["wall_s"] / 3600.0, 4),
               "eval_s": round(time.perf_counter() - t0, 1), "score": round(result["score"], 4),
               "success": round(o["success_rate"], 4), "collision": round(o["collision_rate"], 4),
               "stuck": round(o["stuck_rate"], 4),
               **{curve.CELL_PREFIX + c["key"]: round(c["success_rate"], 4)
                  for c in result["cells"]}}
        st["dev_curve"].append(row)
        st["last_snapshot_update"] = u
        every = self.cfg.snapshot_every_s
        st["next_snapshot_s"] = every * (math.floor(st["wall_s"] / every) + 1)
        if st["best"] is None or result["score"] > st["best"]["score"]:
            st["best"] = {"update": u, "stage": row["stage"], "robot_steps": row["robot_steps"],
                          "wall_h": row["wall_h"], "score": result["score"],
                          "score_rule": result["score_rule"], "overall": o,
                          "cells": result["cells"], "seeds": result["seeds"],
                          "neighbours": result["neighbours"], "noise": result["noise"],
                          "safety": result["safety"],
                          "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
        self.save()
        self.settle_snapshots()
        return result

    def settle_snapshots(self) -> None:
        """Make the files match the state: the best snapshot becomes ``best.onnx`` (with
        ``best.json``), every other snapshot file goes, ``dev_curve.csv`` is rewritten from
        the state's rows. Idempotent, so a run killed between its checkpoint and these
        moves is put right on resume; files a fresh run's state does not know (an earlier
        run's in the same directory) are removed, as its log is."""
        st, snaps = self.state, self.out / "snapshots"
        best = st["best"]
        if best is not None and (snaps / f"u{best['update']}.onnx").exists():
            os.replace(snaps / f"u{best['update']}.onnx", self.out / "best.onnx")
        for p in snaps.glob("u*.onnx"):
            p.unlink()
        if snaps.is_dir() and not any(snaps.iterdir()):
            snaps.rmdir()
        if best is None:
            for name in ("best.onnx", "best.json"):
                (self.out / name).unlink(missing_ok=True)
        else:
            write_json(self.out / "best.json", best)
        if st["dev_curve"]:
            write_text(self.out / curve.DEV_CURVE, curve.curve_text(st["dev_curve"]))
        else:
            (self.out / curve.DEV_CURVE).unlink(missing_ok=True)

    def _abort_evaluation(self, signum: int, frame: object) -> None:
        """Ctrl-C during a dev-suite evaluation: abandon it (it reruns on --resume)."""
        self.interrupted = True
        if os.getpid() == self._eval_pid:       # not again from each forked worker
            print("\ngiant_train: Ctrl-C -- abandoning the dev-suite evaluation, saving a "
                  "checkpoint (--resume evaluates this snapshot again)", file=sys.stderr)
        raise KeyboardInterrupt

    # ------------------------------------------------------------------ the loop
    def run(self, max_updates: int | None = None, progress: bool = True) -> int:
        from tqdm import tqdm

        total = self.cfg.bc.robot_steps + self.cfg.ppo.robot_steps
        log = self.out / "train_log.csv"
        self.out.mkdir(parents=True, exist_ok=True)
        with (self.out / "provenance.jsonl").open("a") as f:
            f.write(json.dumps({"from_update": int(self.state["update"]), **stamp()}) + "\n")
        trim_log(log, int(self.state["update"]))
        new_log = not log.exists()
        scen_log = self.out / SCENARIO_LOG
        trim_log(scen_log, int(self.state["update"]), SCENARIO_FIELDS)
        new_scen_log = not scen_log.exists()
        previous = signal.signal(signal.SIGINT, self._on_sigint)
        bar = tqdm(total=int(total), initial=int(self.state["bc_steps"] + self.state["ppo_steps"]),
                   unit="step", disable=not progress, dynamic_ncols=True)
        done_updates = 0
        try:
            if self.snapshots_on or self.state["best"] is not None:
                self.settle_snapshots()
            if self.snapshot_due():            # one a Ctrl-C abandoned before the checkpoint
                self.snapshot()
            with log.open("a", newline="") as f, scen_log.open("a", newline="") as fs:
                writer = csv.DictWriter(f, CSV_FIELDS, extrasaction="ignore")
                scen_writer = csv.DictWriter(fs, SCENARIO_FIELDS)
                if new_log:
                    writer.writeheader()
                if new_scen_log:
                    scen_writer.writeheader()
                while not self.done() and not self.interrupted:
                    before = self.state["bc_steps"] + self.state["ppo_steps"]
                    row = self.step()
                    writer.writerow({k: (round(v, 5) if isinstance(v, float) else v)
                                     for k, v in row.items()})
                    f.flush()
                    bar.update(int(row["robot_steps"] - before))
                    bar.set_postfix(stage=row["stage"], succ=f"{row['success']:.2f}",
                                    coll=f"{row['collision']:.2f}",
                                    rew=f"{row['reward_per_step']:.3f}")
                    done_updates += 1
                    if self.snapshot_due():
                        self.snapshot()
                    if self.state["update"] % self.cfg.checkpoint_every == 0:
                        scen_writer.writerows(self.scenario_rows())
                        fs.flush()
                        self.save()
                    if max_updates is not None and done_updates >= max_updates:
                        break
        finally:
            bar.close()
            signal.signal(signal.SIGINT, previous)
            if self.scenario_pending:       # the updates since the last row, as checkpointed
                with scen_log.open("a", newline="") as fs:
                    csv.DictWriter(fs, SCENARIO_FIELDS).writerows(self.scenario_rows())
            self.save()
        if self.interrupted:
            print(f"giant_train: interrupted; checkpoint saved to {self.out / 'checkpoint.pt'}",
                  file=sys.stderr)
            return 130
        return 0

    def scenario_rows(self) -> list[dict[str, Any]]:
        """The ``scenario_log.csv`` rows for the counts since the last ones (then cleared)."""
        cur = self.env.curriculum
        weights = dict(zip(cur.names, cur.weights().tolist(), strict=True))
        recent = cur.state()
        rows = []
        for name in cur.names:
            a, c, t = self.scenario_counts.get(name, (0, 0, 0))
            n = a + c + t
            rows.append({"update": self.state["update"],
                         "robot_steps": int(self.state["bc_steps"] + self.state["ppo_steps"]),
                         "scenario": name, "episodes": n,
                         "success": round(a / n, 4) if n else "",
                         "collision": round(c / n, 4) if n else "",
                         "timeout": round(t / n, 4) if n else "",
                         "recent_success": round(recent[name], 4),
                         "weight": round(weights[name], 4)})
        self.scenario_counts, self.scenario_pending = {}, False
        return rows

    def _on_sigint(self, signum: int, frame: object) -> None:
        if self.interrupted:   # a second Ctrl-C: stop now (the finally block still saves)
            raise KeyboardInterrupt
        self.interrupted = True
        print("\ngiant_train: Ctrl-C -- finishing this update, then saving a checkpoint",
              file=sys.stderr)


def plot_curves(log: Path, out: Path) -> Path | None:
    """Learning curves (success / collision rates and reward per step) from the CSV log."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    if not log.exists():        # a checkpoint copied without its log still exports
        return None
    with log.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    x = np.array([float(r["robot_steps"]) for r in rows]) / 1e6

    def col(name: str) -> np.ndarray:
        return np.array([float(r[name]) if r[name] not in ("", "nan") else np.nan for r in rows])

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    ax[0].plot(x, col("success"), label="success")
    ax[0].plot(x, col("collision"), label="collision")
    ax[0].set_xlabel("robot-steps (M)")
    ax[0].set_ylim(0, 1)
    ax[0].legend()
    ax[1].plot(x, col("reward_per_step"), label="reward / step (PPO)")
    ax[1].plot(x, col("bc_loss"), label="BC loss")
    ax[1].set_xlabel("robot-steps (M)")
    ax[1].legend()
    fig.tight_layout()
    write_figure(out, fig, dpi=90)
    plt.close(fig)
    return out


def spent_s(state: dict) -> float:
    """The command's time so far, over all resumes: training plus dev-suite evaluation.

    ``max_wall_h`` caps this sum, so that "trained in 3 h" holds for the whole command and
    the snapshots cannot stretch it; the curve's hours stay training hours (``wall_s``).
    """
    return float(state["wall_s"]) + float(state.get("eval_s", 0.0))


def wall_cap_reached(cfg: TrainConfig, state: dict) -> bool:
    """``max_wall_h`` is reached: the time spent (``spent_s``) plus, when snapshots are on,
    as long as the last evaluation took, kept for the final snapshot's."""
    cap = cfg.max_wall_h
    curve = state.get("dev_curve") or []
    reserve = (float(curve[-1].get("eval_s", 0.0))
               if cfg.snapshot_every_s > 0 and curve else 0.0)
    return cap > 0 and spent_s(state) + reserve >= cap * 3600.0


def card_status(cfg: TrainConfig, state: dict) -> str:
    """The model card's status line: which stopping rule ended the run, if any did."""
    cap = cfg.max_wall_h
    if state["bc_steps"] >= cfg.bc.robot_steps and state["ppo_steps"] >= cfg.ppo.robot_steps:
        return "finished: the configured budgets are spent"
    if state["bc_steps"] >= cfg.bc.robot_steps and wall_cap_reached(cfg, state):
        return (f"finished: wall-clock cap reached (max_wall_h = {cap:g} h of training and "
                f"dev-suite evaluation, "
                f"before the {cfg.ppo.robot_steps:.3g} PPO robot-step budget)")
    return (f"INTERMEDIATE: stopped before the configured budgets ({cfg.bc.robot_steps:.3g} "
            f"DAgger + {cfg.ppo.robot_steps:.3g} PPO robot-steps"
            + (f" or {cap:g} h" if cap > 0 else "") + "); `giant_train --resume` continues it")


def selection_lines(state: dict, dev_curve: tuple[Path, Path | None] | None,
                    shipped_best: bool) -> list[str]:
    """The card's lines on which actor is shipped and why."""
    best = state.get("best")
    if not shipped_best or best is None:
        why = ("no dev-suite snapshots (snapshot_every_s = 0)" if best is None
               else "best.onnx was missing or did not match best.json")
        return [f"- shipped model: the actor at the last update ({why})"]
    o = best["overall"]
    files = (f"`{dev_curve[0].name}`" + (f", `{dev_curve[1].name}`" if dev_curve[1] else "")
             if dev_curve else "none")
    return [f"- shipped model: the best development-split snapshot, update {best['update']} "
            f"({best['stage']}, {best['robot_steps']} robot-steps, {best['wall_h']:.2f} h of "
            f"training) of {len(state.get('dev_curve', []))} snapshots"
            + (" (the last update)" if best["update"] == state["update"]
               else ", not the last update"),
            f"- selection: score {best['score']:.4f} = {best['score_rule']}; dev suite "
            f"(config/dev_suite.yaml) on development seeds {best['seeds'][0]}..{best['seeds'][1]}"
            f", {best['neighbours']} neighbours, policy alone: success {o['success_rate']:.3f}, "
            f"collision {o['collision_rate']:.3f}, stuck {o['stuck_rate']:.3f} over "
            f"{o['robots']} robots",
            f"- dev-split learning curve (every snapshot): {files}; dev-suite evaluation time "
            f"{state.get('eval_s', 0.0) / 3600:.2f} h, not in the curve's training hours"]


def training_machines(out: Path) -> list[str]:
    """The distinct machines (CPU model, logical cores) of a run's starts and resumes, from
    ``<out>/provenance.jsonl``: the wall time and steps of a card depend on them."""
    seen: list[str] = []
    try:
        lines = (out / "provenance.jsonl").read_text().splitlines()
    except OSError:
        return seen
    for line in lines:
        try:
            d = json.loads(line)
        except ValueError:
            continue
        m = f"{d.get('cpu_model', '?')} ({d.get('logical_cores', '?')} logical cores)"
        if m not in seen:
            seen.append(m)
    return seen


def write_model_card(path: Path, cfg: TrainConfig, state: dict, argv: list[str],
                     last: dict | None, curve: Path | None = None,
                     extra: dict[str, dict] | None = None,
                     selection: list[str] | None = None,
                     machines: list[str] | None = None) -> None:
    """The model card; ``extra`` maps further section titles to JSON-able configs,
    ``selection`` holds the lines on the shipped checkpoint (``selection_lines``),
    ``machines`` the CPUs the training ran on (``training_machines``)."""
    trained = state.get("commands") or ["(not recorded)"]
    lines = [f"# {path.stem} model card", "",
             f"- variant: `{cfg.variant}`",
             "- training command(s): " + "; ".join(f"`{c}`" for c in trained),
             f"- written by: `giant_train {' '.join(argv)}`",
             f"- seed: {cfg.seed}",
             f"- robot-steps: {int(state['bc_steps'])} behaviour cloning (DAgger) + "
             f"{int(state['ppo_steps'])} PPO",
             f"- updates: {state['update']}",
             f"- wall time: {spent_s(state) / 3600:.2f} h ({state['wall_s'] / 3600:.2f} h "
             f"training + {state.get('eval_s', 0.0) / 3600:.2f} h dev-suite evaluation)",
             "- trained on: " + ("; ".join(machines) if machines else "(not recorded)"),
             "- status: " + card_status(cfg, state), *(selection or []),
             "- produced by this repository's `giant_train` "
             "(giant_experiments/training); config below",
             f"- learning curve: `{curve.name}`" if curve else "- learning curve: none", "",
             "## Final training metrics", "", "```json", json.dumps(last or {}, indent=2), "```",
             "", "## Config", "", "```json", json.dumps(cfg.to_dict(), indent=2), "```", ""]
    for title, section in (extra or {}).items():
        lines += [f"## {title}", "", "```json", json.dumps(section, indent=2), "```", ""]
    lines += ["## Provenance of this card (the training runs': provenance.jsonl)", "",
              "```json", json.dumps(stamp(["giant_train", *argv]), indent=2), "```", ""]
    write_text(path, "\n".join(lines))


def resolve_config(base: dict[str, Any], sets: list[str], variant: str | None = None,
                   seed: int | None = None, output_dir: str | None = None) -> TrainConfig:
    """``base`` (a config dict) with ``KEY=VALUE`` overrides and the CLI's flags applied.

    Raises ``KeyError`` for an unknown key and ``ValueError`` for a bad value, so that the
    caller can print one clear error.
    """
    d = json.loads(json.dumps(base))          # deep copy; the checkpoint's dict stays intact
    for item in sets:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE, e.g. ppo.robot_steps=5e6")
        node = d
        *parents, leaf = key.split(".")
        for p in parents:
            node = node[p]
        if leaf not in node:
            raise KeyError(key)
        node[leaf] = _set_value(value)
    for k, v in (("variant", variant), ("seed", seed), ("output_dir", output_dir)):
        if v is not None:
            d[k] = v
    return from_dict(d)


def _set_value(text: str) -> Any:
    """A ``--set`` value: JSON where it parses (numbers, true/false, lists, mappings), else
    the text itself (``variant=no_gp``); the config's checks then judge it by its key."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="giant_train", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", help="training YAML (default config/train.yaml)")
    ap.add_argument("--variant", choices=list(TRAIN_VARIANTS))
    ap.add_argument("--seed", type=int)
    ap.add_argument("--output-dir")
    ap.add_argument("--resume", action="store_true",
                    help="continue from the checkpoint, with the config stored in it "
                         "(--set changes single values)")
    ap.add_argument("--max-updates", type=int, help="stop after this many updates (this run)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a config value, e.g. --set ppo.robot_steps=5e6")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--export-only", metavar="DIR",
                    help="export the output dir's checkpoint as it is (ONNX, model card, "
                         "learning curve) into DIR, without training")
    args = ap.parse_args(argv)
    payload = None
    if args.resume or args.export_only:
        if args.config:
            print("giant_train: error: --config cannot be combined with --resume/--export-only: "
                  "a resumed run continues with the config stored in its checkpoint; change "
                  "single values with --set", file=sys.stderr)
            return 2
        out_dir = Path(args.output_dir or load_train_config(None).output_dir)
        try:
            payload = load_checkpoint(out_dir / "checkpoint.pt")
        except CheckpointError as e:
            print(f"giant_train: error: {e}", file=sys.stderr)
            return 2
    try:
        # A resumed run starts from its own config (the --set values it was started with
        # included), not from today's train.yaml: otherwise forgetting one --set on resume
        # would silently change the budget or the worlds' description half-way.
        base = (from_dict(payload["config"], "checkpoint config").to_dict()
                if payload is not None else load_train_config(args.config).to_dict())
        cfg = resolve_config(base, args.set, variant=args.variant, seed=args.seed,
                             output_dir=args.output_dir)
        if payload is not None and cfg.variant != payload["config"]["variant"]:
            raise ValueError(f"--variant {cfg.variant} does not match the checkpoint's "
                             f"variant {payload['config']['variant']!r}")
    except (KeyError, ValueError) as e:
        print(f"giant_train: error: bad config or --set: {e}", file=sys.stderr)
        return 2
    torch.set_num_threads(cfg.threads)
    retain_freed_memory()
    out = Path(cfg.output_dir)
    trainer = Trainer(cfg, out, pick_device(cfg.device))
    if payload is not None:
        trainer.restore(payload)
        print(f"giant_train: loaded update {trainer.state['update']}", file=sys.stderr)
    if args.export_only:
        export(trainer, out, Path(args.export_only), argv)
        return 0
    if trainer.snapshots_on:
        try:       # a bad suite fails now, not at the first snapshot half an hour in
            trainer.suite = trainer.run_suite()
        except ConfigError as e:
            print(f"giant_train: error: dev suite: {e}", file=sys.stderr)
            return 2
    trainer.state.setdefault("commands", []).append("giant_train " + " ".join(argv))
    code = trainer.run(args.max_updates, progress=not args.no_progress)
    if code == 0 and trainer.done():
        export(trainer, out, out, argv)
    else:
        plot_curves(out / "train_log.csv", out / "learning_curve.png")
    return code


def trim_log(log: Path, update: int, fields: list[str] = CSV_FIELDS) -> None:
    """Keep only the CSV rows (of columns ``fields``) the checkpoint has seen (``update`` and
    before), and no torn last line: a run killed after its last checkpoint logged updates
    that ``--resume`` will redo, and a kill mid-write can leave half a row. Rewritten
    atomically."""
    if not log.exists():
        return
    text = log.read_text()
    lines = text.splitlines(keepends=True)
    if not lines:
        log.unlink()
        return
    keep = [lines[0]]
    for line in lines[1:]:
        row = next(csv.reader([line]), [])
        if (not line.endswith("\n") or len(row) != len(fields)
                or not row[0].isdigit() or int(row[0]) > update):
            break
        keep.append(line)
    if len(keep) != len(lines):
        write_text(log, "".join(keep))


def export(trainer: Trainer, out: Path, dest: Path, argv: list[str]) -> Path:
    """ONNX model, model card and learning curves of the trainer's state in ``dest``: the
    model is the best dev-suite snapshot (``out/best.onnx``) when the run has one, else the
    actor as it is."""
    cfg = trainer.cfg
    dest.mkdir(parents=True, exist_ok=True)
    task = trainer.env.task
    model = dest / task.model_file
    best, best_file = trainer.state.get("best"), out / "best.onnx"
    shipped_best = (best is not None and best_file.is_file()
                    and hashlib.sha256(best_file.read_bytes()).hexdigest() == best["sha256"])
    if shipped_best:
        write_bytes(model, best_file.read_bytes())
    else:
        if best is not None:
            print(f"giant_train: warning: {best_file} is missing or is not the snapshot "
                  "best.json records; exporting the last update instead", file=sys.stderr)
        export_onnx(trainer.model.cpu(), model)
    dev_curve = None
    if (out / curve.DEV_CURVE).is_file():
        copy_csv = write_bytes(dest / f"{model.stem}_{curve.DEV_CURVE}",
                               (out / curve.DEV_CURVE).read_bytes())
        dev_curve = (copy_csv, curve.plot_runs([(model.stem, curve.read_curve(copy_csv))],
                                               copy_csv.with_suffix(".png")))
    learning = plot_curves(out / "train_log.csv", dest / f"{model.stem}_learning_curve.png")
    rows = []
    if (out / "train_log.csv").exists():
        with (out / "train_log.csv").open() as f:
            rows = list(csv.DictReader(f))
    write_model_card(model.with_suffix(".md"), cfg, trainer.state, argv,
                     rows[-1] if rows else None, learning, task.card_sections() or None,
                     selection_lines(trainer.state, dev_curve, shipped_best),
                     training_machines(out))
    print(f"giant_train: wrote {model}")
    return model


if __name__ == "__main__":
    sys.exit(main())

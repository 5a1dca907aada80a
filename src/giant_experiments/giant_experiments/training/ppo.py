"""PPO in the CleanRL style: a rollout buffer, GAE, the clipped surrogate, readable top to bottom.

Robot slots of the vectorised environment are independent sequences; a slot that is not
alive (its robot finished and waits for its world to restart) contributes nothing. A
robot that reaches the time limit is truncated, not terminated: its last step bootstraps
from the critic's value of the observation it ended in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from giant_experiments.network import ActorCritic
from giant_experiments.training.config import PPOConfig


def gae(rewards: np.ndarray, values: np.ndarray, last_values: np.ndarray, alive: np.ndarray,
        terminal: np.ndarray, truncated: np.ndarray, bootstrap: np.ndarray,
        gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimation over (T, B) arrays.

    ``last_values`` (B,) is V of the observation after the last step; ``bootstrap`` (T, B)
    holds V(final observation) where ``truncated``. Returns (advantages, returns).
    """
    T = rewards.shape[0]
    adv = np.zeros_like(rewards, dtype=np.float64)
    last = np.zeros(rewards.shape[1])
    for t in reversed(range(T)):
        nxt = last_values if t == T - 1 else values[t + 1]
        next_v = np.where(terminal[t], 0.0, np.where(truncated[t], bootstrap[t], nxt))
        delta = rewards[t] + gamma * next_v - values[t]
        cont = ~(terminal[t] | truncated[t])
        last = delta + gamma * lam * np.where(cont, last, 0.0)
        last = np.where(alive[t], last, 0.0)
        adv[t] = last
    return adv.astype(np.float32), (adv + values).astype(np.float32)


@dataclass
class Rollout:
    """T steps of B robot slots."""

    obs: dict[str, np.ndarray]
    actions: np.ndarray
    logp: np.ndarray
    values: np.ndarray
    rewards: np.ndarray
    alive: np.ndarray
    terminal: np.ndarray
    truncated: np.ndarray
    bootstrap: np.ndarray
    last_values: np.ndarray

    def flat_alive(self, adv: np.ndarray, ret: np.ndarray) -> dict[str, np.ndarray]:
        """Samples of alive slots only, flattened over time and slots."""
        m = self.alive.reshape(-1)
        out = {f"obs.{k}": v.reshape((-1,) + v.shape[2:])[m] for k, v in self.obs.items()}
        out.update(actions=self.actions.reshape(-1, 2)[m], logp=self.logp.reshape(-1)[m],
                   values=self.values.reshape(-1)[m], adv=adv.reshape(-1)[m],
                   ret=ret.reshape(-1)[m])
        return out


def _obs(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k[4:]: v for k, v in batch.items() if k.startswith("obs.")}


def ppo_update(model: ActorCritic, opt_actor: torch.optim.Optimizer,
               opt_critic: torch.optim.Optimizer, data: dict[str, np.ndarray], cfg: PPOConfig,
               rng: np.random.Generator, device: torch.device, actor: bool = True
               ) -> dict[str, float]:
    """``cfg.epochs`` epochs of clipped-surrogate (actor) and value-regression (critic) steps.

    ``actor=False`` trains the critic only (warm-up after behaviour cloning).
    """
    n = len(data["adv"])
    t = {k: torch.as_tensor(v, device=device) for k, v in data.items()}
    adv = t["adv"]
    t["adv"] = (adv - adv.mean()) / (adv.std() + 1e-8)
    stats = {"actor_loss": 0.0, "critic_loss": 0.0, "approx_kl": 0.0, "clip_frac": 0.0}
    count = 0
    for _ in range(cfg.epochs):
        order = rng.permutation(n)
        for start in range(0, n, cfg.minibatch):
            idx = torch.as_tensor(order[start:start + cfg.minibatch], device=device)
            mb = {k: v[idx] for k, v in t.items()}
            obs = _obs(mb)
            value = model.critic(obs)
            critic_loss = 0.5 * torch.mean((value - mb["ret"]) ** 2)
            opt_critic.zero_grad()
            critic_loss.backward()
            nn.utils.clip_grad_norm_(model.critic.parameters(), cfg.max_grad_norm)
            opt_critic.step()
            stats["critic_loss"] += critic_loss.item()
            if actor:
                dist = model.actor.distribution(obs)
                logp = dist.log_prob(mb["actions"]).sum(-1)
                ratio = torch.exp(logp - mb["logp"])
                a = mb["adv"]
                surrogate = torch.min(ratio * a, torch.clamp(ratio, 1 - cfg.clip, 1 + cfg.clip) * a)
                actor_loss = -surrogate.mean() - cfg.entropy * dist.entropy().sum(-1).mean()
                opt_actor.zero_grad()
                actor_loss.backward()
                nn.utils.clip_grad_norm_(model.actor.parameters(), cfg.max_grad_norm)
                opt_actor.step()
                with torch.no_grad():
                    stats["approx_kl"] += float(((ratio - 1) - torch.log(ratio)).mean())
                    stats["clip_frac"] += float(((ratio - 1).abs() > cfg.clip).float().mean())
                stats["actor_loss"] += actor_loss.item()
            count += 1
    return {k: v / max(count, 1) for k, v in stats.items()}


def bc_update(model: ActorCritic, opt_actor: torch.optim.Optimizer, obs: dict[str, np.ndarray],
              labels: np.ndarray, epochs: int, minibatch: int, rng: np.random.Generator,
              device: torch.device) -> float:
    """Behaviour cloning: regress the actor's mean action onto the expert's labels (MSE)."""
    n = len(labels)
    t = {k: torch.as_tensor(v, device=device) for k, v in obs.items()}
    y = torch.as_tensor(labels, dtype=torch.float32, device=device)
    total, count = 0.0, 0
    for _ in range(epochs):
        order = rng.permutation(n)
        for start in range(0, n, minibatch):
            idx = torch.as_tensor(order[start:start + minibatch], device=device)
            loss = torch.mean((model.actor({k: v[idx] for k, v in t.items()}) - y[idx]) ** 2)
            opt_actor.zero_grad()
            loss.backward()
            opt_actor.step()
            total += loss.item()
            count += 1
    return total / max(count, 1)


class ReplayBuffer:
    """A ring buffer of (observation, expert label) pairs for DAgger's aggregated dataset."""

    def __init__(self, capacity: int, example: dict[str, np.ndarray], labels: np.ndarray):
        self.capacity = int(capacity)
        self.obs = {k: np.zeros((self.capacity,) + v.shape[1:], v.dtype)
                    for k, v in example.items()}
        self.labels = np.zeros((self.capacity,) + labels.shape[1:], np.float32)
        self.size = 0
        self.head = 0

    def add(self, obs: dict[str, np.ndarray], labels: np.ndarray) -> None:
        n = len(labels)
        idx = (self.head + np.arange(n)) % self.capacity
        for k, v in obs.items():
            if v.shape[1:] != self.obs[k].shape[1:]:   # e.g. a different neighbour padding
                raise ValueError(f"buffer field {k}: shape {v.shape[1:]} != "
                                 f"{self.obs[k].shape[1:]}")
            self.obs[k][idx] = v
        self.labels[idx] = labels
        self.head = int((self.head + n) % self.capacity)
        self.size = min(self.capacity, self.size + n)

    def sample(self, n: int, rng: np.random.Generator
               ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        idx = rng.integers(0, self.size, n)
        return {k: v[idx] for k, v in self.obs.items()}, self.labels[idx]


def bc_replay_update(model: ActorCritic, opt_actor: torch.optim.Optimizer,
                     buffer: ReplayBuffer, steps: int, minibatch: int,
                     rng: np.random.Generator, device: torch.device) -> float:
    """``steps`` behaviour-cloning gradient steps on minibatches drawn from ``buffer``."""
    total = 0.0
    for _ in range(steps):
        obs, y = buffer.sample(minibatch, rng)
        pred = model.actor({k: torch.as_tensor(v, device=device) for k, v in obs.items()})
        loss = torch.mean((pred - torch.as_tensor(y, device=device)) ** 2)
        opt_actor.zero_grad()
        loss.backward()
        opt_actor.step()
        total += loss.item()
    return total / max(steps, 1)

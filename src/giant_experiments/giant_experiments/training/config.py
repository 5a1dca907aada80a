"""``config/train.yaml`` as typed dataclasses; one place for every training constant."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from giant_local_nav.params import VARIANTS

from giant_common.config import ConfigError, config_dir, load_yaml

EXPERTS = ("nh-orca", "potential_field")
DRL_NAV = "drl_nav"
TRAIN_VARIANTS = (*VARIANTS, DRL_NAV)
"""What ``giant_train`` can train: the GIANT variants and the DRL-Nav baseline (its
observation, network and reward in ``config/drl_nav.yaml``; same PPO / DAgger machinery)."""


@dataclass
class EnvConfig:
    worlds: int = 32
    max_robots: int = 16
    scenarios: list[str] = field(default_factory=lambda: ["random", "circle", "plus",
                                                          "doorway", "room", "hallway"])
    robots: dict[str, list[int]] = field(default_factory=dict)
    max_episode_s: float = 60.0
    noise: bool = True


@dataclass
class RewardConfig:
    goal: float = 15.0
    collision: float = -25.0
    social: float = -0.25
    personal_space: float = 0.3
    progress: float = 2.5


@dataclass
class PPOConfig:
    lr_actor: float = 2e-5
    lr_critic: float = 4e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    epochs: int = 10
    clip: float = 0.2
    entropy: float = 0.0
    rollout_steps: int = 32
    minibatch: int = 4096
    max_grad_norm: float = 0.5
    critic_warmup_updates: int = 5
    robot_steps: float = 2e6
    init_log_std: float = -2.3


@dataclass
class BCConfig:
    expert: str = "nh-orca"
    robot_steps: float = 1e6
    beta_start: float = 1.0
    beta_end: float = 0.2
    lr: float = 1e-3
    epochs: int = 2
    minibatch: int = 2048
    rollout_steps: int = 32
    buffer_size: int = 400000


@dataclass
class TrainConfig:
    seed: int = 0
    variant: str = "giant"
    device: str = "auto"
    threads: int = 2
    env: EnvConfig = field(default_factory=EnvConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    bc: BCConfig = field(default_factory=BCConfig)
    checkpoint_every: int = 10
    output_dir: str = "results/train"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _build(cls: type, data: dict[str, Any], where: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown}; accepted: {sorted(known)}")
    kwargs = {}
    for name, value in data.items():
        default = known[name].default_factory() if callable(known[name].default_factory) \
            else known[name].default
        if is_dataclass(default):
            kwargs[name] = _build(type(default), value, f"{where}.{name}")
        elif isinstance(default, bool) or not isinstance(default, int | float):
            kwargs[name] = value
        elif isinstance(value, int | float | str) and not isinstance(value, bool):
            # PyYAML reads "1.0e6" (no sign in the exponent) as a string: accept it as a number.
            try:
                kwargs[name] = type(default)(float(value)) if isinstance(default, int) \
                    else float(value)
            except ValueError as e:
                raise ConfigError(f"{where}.{name}: expected a number, got {value!r}") from e
            if isinstance(default, int) and float(value) != int(float(value)):
                raise ConfigError(f"{where}.{name}: expected an integer, got {value!r}")
        else:
            kwargs[name] = value
    return cls(**kwargs)


def from_dict(data: dict[str, Any], where: str = "train config") -> TrainConfig:
    cfg = _build(TrainConfig, data, where)
    if cfg.variant not in TRAIN_VARIANTS:
        raise ConfigError(f"{where}: variant '{cfg.variant}' invalid; accepted: "
                          f"{list(TRAIN_VARIANTS)}")
    if cfg.device not in ("auto", "cpu", "cuda"):
        raise ConfigError(f"{where}: device '{cfg.device}' invalid; accepted: auto, cpu, cuda")
    if cfg.bc.expert not in EXPERTS:
        raise ConfigError(f"{where}: bc.expert '{cfg.bc.expert}' invalid; accepted: "
                          f"{list(EXPERTS)}")
    if cfg.env.worlds < 1 or cfg.env.max_robots < 1:
        raise ConfigError(f"{where}: env.worlds and env.max_robots must be >= 1")
    return cfg


def load_train_config(path: str | Path | None = None) -> TrainConfig:
    """Read ``config/train.yaml`` (or ``path``)."""
    p = Path(path) if path else config_dir() / "train.yaml"
    return from_dict(load_yaml(p) or {}, str(p))

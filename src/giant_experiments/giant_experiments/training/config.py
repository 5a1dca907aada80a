"""``config/train.yaml`` as typed dataclasses; one place for every training constant.

Loaded with the workspace's one loader (``giant_common.config``): a typo, a wrong type or an
out-of-range value is a ConfigError naming the key (``ppo.epochs``) and the accepted values.
``--set`` values and a resumed checkpoint's stored config go through the same checks.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from giant_common.config import (
    FINITE,
    NON_NEGATIVE,
    POSITIVE,
    Check,
    Checked,
    choice,
    coerce,
    config_dir,
    from_params,
    in_range,
    load_yaml,
    need,
    non_empty,
    param,
)
from giant_experiments.training.curriculum import MODES as CURRICULA
from giant_local_nav import variants

EXPERTS = ("nh-orca", "nh-orca-safe", "potential_field")
NEIGHBOUR_VISIBILITY = ("range", "lidar")
DEVICES = ("auto", "cpu", "cuda")
DRL_NAV = variants.DRL_NAV.key
TRAIN_VARIANTS = variants.VARIANTS
"""What ``giant_train`` can train: the GIANT variants and the DRL-Nav baseline (its
observation, network and reward in ``config/drl_nav.yaml``; same PPO / DAgger machinery)."""

AT_LEAST_ONE = in_range(1)
UNIT = in_range(0.0, 1.0)
NON_EMPTY_LIST = Check("a non-empty list of scenario names", lambda v: len(v) > 0)


@dataclass
class EnvConfig(Checked):
    worlds: int = param(32, check=AT_LEAST_ONE)
    max_robots: int = param(16, check=AT_LEAST_ONE)
    scenarios: tuple[str, ...] = param(("random", "circle", "plus", "doorway", "room",
                                        "hallway"), check=NON_EMPTY_LIST)
    robots: Any = field(default_factory=dict)
    """dict[str, list[int]]: scenario name -> [lo, hi] robot count per episode; checked by
    ``robot_ranges`` (a mapping of lists, which the flat parameter coercion does not take)."""
    max_episode_s: float = param(60.0, check=POSITIVE)
    noise: bool = param(True)
    neighbours: str = param("range", check=choice(*NEIGHBOUR_VISIBILITY),
                            note="range: every robot within LiDAR range (ground truth); lidar: "
                                 "only robots the observer's own beams hit now, as its LiDAR "
                                 "tracker reports them (tracks are published only while seen)")
    curriculum: str = param("uniform", check=choice(*CURRICULA),
                            note="how a world draws its next scenario: uniform, or adaptive "
                                 "(more often where robots fail; training/curriculum.py)")
    curriculum_floor: float = param(0.1, check=POSITIVE,
                                    note="adaptive: weight = floor + (1 - recent success)")
    curriculum_horizon: float = param(200.0, check=in_range(1.0),
                                      note="adaptive: robot-episodes the success average spans")

    def __post_init__(self) -> None:
        super().__post_init__()
        self.robots = robot_ranges(self.robots)


@dataclass
class RewardConfig(Checked):
    goal: float = param(15.0, check=FINITE)
    collision: float = param(-25.0, check=FINITE)
    social: float = param(-0.25, check=FINITE)
    personal_space: float = param(0.3, check=POSITIVE, note="m")
    progress: float = param(2.5, check=FINITE)
    static: float = param(0.0, check=FINITE,
                          note="ours (0 = the paper's reward): x (SM - d_static) / SM when the "
                               "nearest wall or obstacle is closer than SM, like r_s for robots")
    static_margin: float = param(0.15, check=POSITIVE, note="SM, m (surface distance)")


@dataclass
class PPOConfig(Checked):
    lr_actor: float = param(2e-5, check=POSITIVE)
    lr_critic: float = param(4e-4, check=POSITIVE)
    gamma: float = param(0.99, check=UNIT)
    gae_lambda: float = param(0.95, check=UNIT)
    epochs: int = param(10, check=AT_LEAST_ONE)
    clip: float = param(0.2, check=POSITIVE)
    entropy: float = param(0.0, check=FINITE)
    rollout_steps: int = param(32, check=AT_LEAST_ONE)
    minibatch: int = param(4096, check=AT_LEAST_ONE)
    max_grad_norm: float = param(0.5, check=POSITIVE)
    critic_warmup_updates: int = param(5, check=NON_NEGATIVE)
    robot_steps: float = param(2e6, check=NON_NEGATIVE)
    init_log_std: float = param(-2.3, check=FINITE)
    critic_scale: float = param(1.0, check=in_range(0.05, 1.0),
                                note="critic widths x this (1 = the actor's, the paper's)")
    anneal_lr: bool = param(False, note="both learning rates fall linearly to 0 over the "
                                        "budget (CleanRL's anneal_lr); false = constant")


@dataclass
class BCConfig(Checked):
    expert: str = param("nh-orca", check=choice(*EXPERTS))
    robot_steps: float = param(1e6, check=NON_NEGATIVE, note="0 = no warm start")
    beta_start: float = param(1.0, check=UNIT)
    beta_end: float = param(0.2, check=UNIT)
    lr: float = param(1e-3, check=POSITIVE)
    epochs: int = param(2, check=AT_LEAST_ONE)
    minibatch: int = param(2048, check=AT_LEAST_ONE)
    rollout_steps: int = param(32, check=AT_LEAST_ONE)
    buffer_size: int = param(400000, check=NON_NEGATIVE, note="0 = no aggregation")


@dataclass
class TrainConfig(Checked):
    seed: int = param(0, check=NON_NEGATIVE)
    variant: str = param("giant", check=choice(*TRAIN_VARIANTS))
    device: str = param("auto", check=choice(*DEVICES))
    threads: int = param(2, check=AT_LEAST_ONE)
    collect_threads: int = param(1, check=AT_LEAST_ONE,
                                 note="torch threads while stepping the worlds")
    env: EnvConfig = field(default_factory=EnvConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    bc: BCConfig = field(default_factory=BCConfig)
    max_wall_h: float = param(0.0, check=NON_NEGATIVE,
                              note="stop when training plus dev-suite evaluation time (over all "
                                   "resumes) reaches this many hours; 0 = only the robot-step "
                                   "budgets")
    checkpoint_every: int = param(10, check=AT_LEAST_ONE)
    snapshot_every_s: float = param(0.0, check=NON_NEGATIVE,
                                    note="training wall seconds between actor snapshots for "
                                         "the learning curve; 0 = none")
    output_dir: str = param("results/train", check=non_empty("results/train"))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


_YAML11_EXPONENT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _yaml_numbers(value: Any) -> Any:
    """PyYAML (YAML 1.1) reads ``1.0e6`` and ``2e6`` -- no sign or no dot -- as strings;
    a training budget written that way is meant as a number."""
    if isinstance(value, Mapping):
        return {k: _yaml_numbers(v) for k, v in value.items()}
    if isinstance(value, str) and _YAML11_EXPONENT.fullmatch(value):
        return float(value)
    return value


def robot_ranges(value: Any, source: str | None = None) -> dict[str, list[int]]:
    """``env.robots``: scenario name -> [lo, hi] robot count, 1 <= lo <= hi."""
    need(isinstance(value, Mapping), "env.robots",
         "a mapping of scenario name -> [lo, hi]", value, source)
    out = {}
    for name, pair in value.items():
        key = f"env.robots.{name}"
        lo, hi = coerce(key, pair, tuple[int, int], source=source)
        need(1 <= lo <= hi, key, "[lo, hi] with 1 <= lo <= hi", pair, source)
        out[str(name)] = [lo, hi]
    return out


def from_dict(data: Any, where: str = "train config") -> TrainConfig:
    """A checked ``TrainConfig`` from a (nested) mapping: the YAML, ``--set`` values applied
    to it, or a checkpoint's stored config."""
    need(isinstance(data, Mapping), "train config", "a mapping of its sections", data, where)
    data = _yaml_numbers(data)
    env = data.get("env")
    robots: Any = {}
    if isinstance(env, Mapping) and "robots" in env:
        env = dict(env)
        robots = env.pop("robots")
        data = {**data, "env": env}
    cfg = from_params(TrainConfig, data, where)
    cfg.env.robots = robot_ranges(robots, where)
    return cfg


def load_train_config(path: str | Path | None = None) -> TrainConfig:
    """Read ``config/train.yaml`` (or ``path``)."""
    p = Path(path) if path else config_dir() / "train.yaml"
    doc = load_yaml(p)
    return from_dict({} if doc is None else doc, str(p))

"""Training tasks: what differs between the methods trained on ``env.VecNavEnv``'s worlds.

VMAS's scenario idea: one environment owns what every method shares -- the batched worlds,
the curriculum of scenarios, the A* paths, the running target, the perception noise, the
scan history, episode ends and world resets -- and a task says only what a method defines
for itself: the sensor its worlds cast (``world_params``, VMAS's ``make_world``), the model
inputs built from what a robot perceives (``observation``), the reward of a step
(``reward``), and its network and exported model (``build_model``, ``model_file``,
``card_sections``). Adding a method is adding a task, not branches in the environment and
the trainer. ``make_task`` picks the task of a training variant.

A task holds no random generator: the environment draws all noise before it asks the task,
so the same seed gives the same worlds whatever the task does with them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from giant_common.robot import SharedParams
from giant_local_nav.observation import (
    ObservationConfig,
    RunningTarget,
    build_observation,
    disc_neighbours,
    neighbour_graph,
    other_indices,
)

from giant_experiments.baselines.drl_nav import (
    DrlNavConfig,
    drl_nav_layout,
    drl_nav_lidar_overrides,
    drl_nav_observation,
    load_drl_nav_config,
)
from giant_experiments.training.config import DRL_NAV, RewardConfig, TrainConfig
from giant_experiments.training.reward import drl_nav_reward, reward, social_distance
from giant_local_nav import variants

if TYPE_CHECKING:
    from giant_experiments.network import ActorCriticPair


@dataclass(frozen=True)
class Perception:
    """What the robots of some worlds perceive now (noise applied), B = worlds x slots.

    Flat per robot: ``frames`` (B, F, beams) scan history in metres, ``poses`` (B, 3),
    own ``velocities`` (B, 2) as (v, w), ``goals`` (B, 2) and the running ``target``.
    Per world, for neighbour features: ``positions`` and ``world_velocities`` (W', N, 2),
    ``present`` (W', N) the slots that hold a robot, ``visible`` (W', N, N) whether robot i
    perceives robot j (None: every present robot, within the LiDAR range the graph keeps).
    """

    frames: np.ndarray
    poses: np.ndarray
    velocities: np.ndarray
    goals: np.ndarray
    target: RunningTarget
    positions: np.ndarray
    world_velocities: np.ndarray
    present: np.ndarray
    visible: np.ndarray | None = None


@dataclass(frozen=True)
class Transition:
    """One step of every world, (W, N) per robot slot, from the simulator's true state.

    ``targets`` are the running targets the robots were shown when they chose the action
    (the progress reward measures toward them); ``commands`` (W, N, 2) the executed (v, w).
    """

    arrived: np.ndarray
    collided: np.ndarray
    prev_positions: np.ndarray
    positions: np.ndarray
    targets: np.ndarray
    commands: np.ndarray
    present: np.ndarray
    static_gap: np.ndarray | None = None   # surface distance to the nearest static body


@runtime_checkable
class Task(Protocol):
    """What a trained method defines; everything else is the environment's."""

    variant: str
    """The training variant (``TrainConfig.variant``; the ONNX model's variant)."""
    obs_cfg: ObservationConfig
    """The model's input layout (beams, frames, horizon, limits)."""
    model_file: str
    """The exported ONNX file's name (its card and curve are named after it)."""

    def world_params(self, params: SharedParams) -> SharedParams:
        """The robot, sensor and noise parameters the batched worlds simulate."""
        ...

    def observation(self, seen: Perception) -> dict[str, np.ndarray]:
        """The model inputs for the perceiving robots, keyed by ONNX input name."""
        ...

    def reward(self, step: Transition) -> np.ndarray:
        """(W, N) reward of every slot for the step (the environment zeroes idle slots)."""
        ...

    def build_model(self) -> ActorCriticPair:
        """A fresh actor-critic pair for ``obs_cfg``."""
        ...

    def card_sections(self) -> dict[str, dict]:
        """Extra model-card sections (title -> JSON-able), e.g. the method's own config."""
        ...


class GiantTask:
    """GIANT and its ablations: 360-degree LiDAR, goal, running target and the neighbour
    graph of ground-truth discs (with the perception noise), the paper's reward (eq. 4-6)."""

    def __init__(self, variant: str, rewards: RewardConfig, params: SharedParams,
                 obs_cfg: ObservationConfig | None = None, critic_scale: float = 1.0) -> None:
        self.variant = variant
        self.critic_scale = critic_scale
        self.obs_cfg = obs_cfg or ObservationConfig.default()
        self.model_file = variants.variant(variant, variants.GIANT_VARIANTS).model_file
        self.rewards = rewards
        self.radius = params.robot.radius

    def world_params(self, params: SharedParams) -> SharedParams:
        return params

    def observation(self, seen: Perception) -> dict[str, np.ndarray]:
        b, m = len(seen.poses), max(seen.positions.shape[1] - 1, 0)
        pts, nvel, valid = disc_neighbours(seen.positions, seen.world_velocities, self.radius,
                                           present=seen.present)
        if seen.visible is not None and m:
            n = seen.positions.shape[1]
            valid = valid & seen.visible[:, np.arange(n)[:, None], other_indices(n)]
        graph = neighbour_graph(pts.reshape(b, m, 2), nvel.reshape(b, m, 2), seen.poses,
                                self.obs_cfg, valid.reshape(b, m))
        return build_observation(self.obs_cfg, self.variant, seen.frames, seen.poses,
                                 seen.velocities, seen.goals, seen.target, graph)

    def reward(self, step: Transition) -> np.ndarray:
        d_min = social_distance(step.positions, step.present, self.radius)
        return reward(self.rewards, step.arrived, step.collided, step.prev_positions,
                      step.positions, step.targets, d_min, step.static_gap)

    def build_model(self) -> ActorCriticPair:
        from giant_experiments.network import ActorCritic, NetConfig

        # getattr: a task pickled in an older checkpoint has no critic_scale (full critic)
        return ActorCritic(self.variant, self.obs_cfg,
                           critic=NetConfig().scaled(getattr(self, "critic_scale", 1.0)))

    def card_sections(self) -> dict[str, dict]:
        return {}


class DrlNavTask:
    """The DRL-Nav baseline (``config/drl_nav.yaml``): the paper's own 512-beam front LiDAR
    cast by the same worlds, scans + local goal (the running target) + velocity and no
    neighbours, its reward with the |w| penalty on the executed turn rate, its network."""

    def __init__(self, config: DrlNavConfig, params: SharedParams,
                 obs_cfg: ObservationConfig | None = None) -> None:
        self.variant = DRL_NAV
        self.config = config
        self.obs_cfg = obs_cfg or drl_nav_layout(config, params)
        self.model_file = variants.DRL_NAV.model_file

    def world_params(self, params: SharedParams) -> SharedParams:
        return replace(params, lidar=replace(params.lidar,
                                             **drl_nav_lidar_overrides(self.obs_cfg)))

    def observation(self, seen: Perception) -> dict[str, np.ndarray]:
        return drl_nav_observation(self.obs_cfg, seen.frames, seen.poses, seen.velocities,
                                   seen.target.point)

    def reward(self, step: Transition) -> np.ndarray:
        return drl_nav_reward(self.config.reward, step.arrived, step.collided,
                              step.prev_positions, step.positions, step.targets,
                              step.commands[..., 1])

    def build_model(self) -> ActorCriticPair:
        from giant_experiments.drl_nav_network import DrlNavActorCritic

        return DrlNavActorCritic(self.obs_cfg, self.config.network)

    def card_sections(self) -> dict[str, dict]:
        return {"DRL-Nav (config/drl_nav.yaml, as trained)": asdict(self.config)}


TASK_MEMBERS = (*Task.__annotations__,
                *(n for n, v in vars(Task).items() if callable(v) and not n.startswith("_")))
"""What a task must provide (read off ``Task``)."""


def check_task(task: object) -> Task:
    """``task`` if it provides every member of ``Task``; TypeError naming the missing ones."""
    missing = [m for m in TASK_MEMBERS if not hasattr(task, m)]
    if missing:
        raise TypeError(f"{type(task).__name__} is not a training task: it lacks {missing} "
                        "(see giant_experiments.training.tasks.Task)")
    return task  # type: ignore[return-value]


def make_task(cfg: TrainConfig, params: SharedParams,
              obs_cfg: ObservationConfig | None = None) -> Task:
    """The task of ``cfg.variant`` (``obs_cfg`` overrides its default input layout)."""
    if cfg.variant == DRL_NAV:
        return DrlNavTask(load_drl_nav_config(), params, obs_cfg)
    return GiantTask(cfg.variant, cfg.reward, params, obs_cfg, cfg.ppo.critic_scale)

"""DRL-Nav baseline (Long et al. 2018), retrained with this repository's ``giant_train``.

The method as its paper defines it, with every constant in ``config/drl_nav.yaml``:

* observation -- the last 3 scans of its own LiDAR (512 beams over the front 180 degrees,
  4 m), the local goal in polar coordinates in the robot frame, and its own (v, w). As the
  GIANT paper retrained it, the local goal is the running target on the robot's own A* path
  (nearest path point + H). Scans are divided by the range and velocities by the limits
  (the GIANT paper retrained DRL-Nav because the released model "lacked normalization of
  the observations"); the goal reads (min(r, clip) / range, cos theta, sin theta), the
  polar coordinates GIANT uses too, continuous where the goal passes behind the robot.
* network -- Conv1D 32 k5 s2 -> Conv1D 32 k3 s2 -> FC 256 -> concat(goal, velocity) ->
  FC 128 -> v = sigmoid, w = tanh (``giant_experiments.drl_nav_network``, torch, training only).
* reward -- +15 on arrival, -15 on collision, 2.5 x progress toward the local goal, and
  -0.1 |w| when |w| > 0.7 rad/s (``training.reward.drl_nav_reward``).

Its LiDAR is faithful rather than resampled: the simulator's exact LiDAR casts any layout,
so training casts the 512-beam front scan from the batched worlds, and this policy asks
whoever runs it for the same sensor through ``lidar_overrides`` (``policy_api.params_for``;
the evaluation harness does so). Upsampling the 360-degree 120-beam scan (3 degrees apart)
to 512 beams would invent detail and lose 0.5 m of range. Fed another LiDAR anyway (a user's
harness, a real robot), the scan is resampled like GIANT's (``observation.ScanResampler``:
minimum per sector, nearest beam for empty sectors, "no return" outside the sensor's view).

Run time is numpy + onnxruntime (``drl_nav.onnx``, batched over robots); no torch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from giant_common.lidar_beams import beam_layout
from giant_common.robot import SharedParams, shared_params
from giant_local_nav.models import shipped_file
from giant_local_nav.observation import (
    METADATA_PREFIX,
    ObservationConfig,
    ScanHistory,
    ScanResampler,
    action_to_command,
    goal_features,
    scan_features,
    velocity_features,
)
from giant_local_nav.onnx_policy import OnnxPolicy
from giant_local_nav.policy_api import EpisodeContext, StepInput, finalize_commands, usable_robots

from giant_common.config import (
    FINITE,
    NON_NEGATIVE,
    POSITIVE,
    Checked,
    ConfigError,
    config_dir,
    in_range,
    load,
    need,
    param,
)
from giant_local_nav import variants

VARIANT = variants.DRL_NAV.key
"""Its name as a model variant (training, ONNX metadata); the evaluation method is
``variants.DRL_NAV.method``."""

MODEL_FILE = variants.DRL_NAV.model_file
LAYOUT_VERSION = 1
"""Version of the DRL-Nav input layout (``DrlNavLayout``); stored in every exported model."""

SIZE = in_range(1)


@dataclass(frozen=True)
class DrlNavObservationParams(Checked):
    """``observation``: the paper's LiDAR and the stacked frames."""

    beams: int = param(check=in_range(8))
    fov_deg: float = param(check=in_range(0.0, 360.0, lo_open=True))
    range_max: float = param(check=POSITIVE)
    frames: int = param(check=SIZE)
    goal_distance_clip: float = param(check=POSITIVE)


@dataclass(frozen=True)
class DrlNavNetworkParams(Checked):
    """``network``: layer sizes of the paper's network (actor and critic each)."""

    conv1_channels: int = param(check=SIZE)
    conv1_kernel: int = param(check=SIZE)
    conv1_stride: int = param(check=SIZE)
    conv2_channels: int = param(check=SIZE)
    conv2_kernel: int = param(check=SIZE)
    conv2_stride: int = param(check=SIZE)
    conv_padding: int = param(check=NON_NEGATIVE)
    scan_features: int = param(check=SIZE)
    hidden: int = param(check=SIZE)
    log_std_init: float = param(check=FINITE)

    def conv_length(self, beams: int) -> int:
        """Positions left after both convolutions (512 beams -> 128 with the paper's sizes)."""
        p = self.conv_padding
        n = (beams + 2 * p - self.conv1_kernel) // self.conv1_stride + 1
        return (n + 2 * p - self.conv2_kernel) // self.conv2_stride + 1


@dataclass(frozen=True)
class DrlNavRewardParams(Checked):
    """``reward``: the paper's terms (added; see ``training.reward.drl_nav_reward``)."""

    goal: float = param(check=FINITE)
    collision: float = param(check=FINITE)
    progress: float = param(check=FINITE)
    rotation: float = param(check=FINITE)
    rotation_threshold: float = param(check=NON_NEGATIVE, note="rad/s")


@dataclass(frozen=True)
class DrlNavConfig:
    """Everything in ``config/drl_nav.yaml``."""

    model: str = param(note='"" = the shipped drl_nav.onnx')
    observation: DrlNavObservationParams = param()
    network: DrlNavNetworkParams = param()
    reward: DrlNavRewardParams = param()

    def __post_init__(self) -> None:
        beams = self.observation.beams
        need(self.network.conv_length(beams) >= 1, "observation.beams",
             "enough for the network's convolutions", beams)


def load_drl_nav_config(path: str | Path | None = None) -> DrlNavConfig:
    """Read ``config/drl_nav.yaml`` (or ``path``); ConfigError names a bad or missing key."""
    return load(DrlNavConfig, Path(path) if path else config_dir() / "drl_nav.yaml")


# --------------------------------------------------------------------------- observation


@dataclass(frozen=True)
class DrlNavLayout(ObservationConfig):
    """The DRL-Nav model inputs, on GIANT's observation machinery with the paper's LiDAR.

    ============ ============= ==========================================================
    input name   shape         features (float32)
    ============ ============= ==========================================================
    ``scans``    (B, F, beams) the last F = 3 scans of the 512-beam, 180-degree, 4 m LiDAR
                               / range_max -> [0, 1]; frame -1 is the current one
    ``goal``     (B, 3)        local goal = running target on the A* path:
                               (min(r, clip) / range_max, cos(theta), sin(theta))
    ``velocity`` (B, 2)        (v / v_max, w / w_max)
    ============ ============= ==========================================================

    Output ``action`` (B, 2): mean action, v in (0, 1), w in (-1, 1) (times the limits).
    The scan history, the resampler, the feature functions and the ONNX checks are GIANT's
    (``observation``, ``onnx_policy``); only the inputs and the metadata differ.
    """

    @classmethod
    def default(cls) -> DrlNavLayout:
        """The layout from the workspace YAML files (``drl_nav.yaml`` and ``robot.yaml``)."""
        return drl_nav_layout()

    def input_shapes(self, variant: str = VARIANT) -> dict[str, tuple[int | str, ...]]:
        """Input name -> shape, in the network's order; ``"batch"`` is free."""
        _check_variant(variant)
        return self.shapes_of(variants.DRL_NAV.inputs)

    def metadata(self, variant: str = VARIANT) -> dict[str, str]:
        """What a model must agree on with its user; stored in the ONNX ``metadata_props``."""
        _check_variant(variant)
        keys = ("layout_version", "beams", "fov_deg", "range_max", "frames", "horizon",
                "goal_distance_clip", "v_max", "w_max")
        values = {"variant": variant, **{k: getattr(self, k) for k in keys}}
        return {METADATA_PREFIX + k: str(v) for k, v in values.items()}


def _check_variant(variant: str) -> None:
    if variant != VARIANT:
        raise ConfigError(f"a DRL-Nav layout has variant {VARIANT!r}, got {variant!r}")


def drl_nav_layout(cfg: DrlNavConfig | None = None,
                   params: SharedParams | None = None) -> DrlNavLayout:
    """The layout from ``drl_nav.yaml`` (LiDAR, frames, clip) and ``robot.yaml`` (limits, H)."""
    o = (cfg or load_drl_nav_config()).observation
    sp = params or shared_params()
    return DrlNavLayout(beams=o.beams, fov_deg=o.fov_deg, range_max=o.range_max,
                        frames=o.frames, horizon=sp.episode.path_horizon,
                        goal_distance_clip=o.goal_distance_clip, max_neighbours=0,
                        v_max=sp.robot.v_max, w_max=sp.robot.w_max,
                        layout_version=LAYOUT_VERSION, path_window=sp.episode.path_window)


def drl_nav_lidar_overrides(layout: DrlNavLayout) -> dict[str, float]:
    """The ``LidarParams`` fields of the paper's sensor (the rest, e.g. range_min, stays)."""
    return {"beams": layout.beams, "fov_deg": layout.fov_deg, "range_max": layout.range_max}


def drl_nav_observation(layout: DrlNavLayout, frames: np.ndarray, poses: np.ndarray,
                        velocities: np.ndarray, local_goals: np.ndarray
                        ) -> dict[str, np.ndarray]:
    """The model inputs for B robots: ``frames`` (B, F, beams) metres (``ScanHistory``),
    ``poses`` (B, 3), own ``velocities`` (B, 2), ``local_goals`` (B, 2) world frame (the
    running target on each robot's path). Training and this policy both call it."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    return {"scans": scan_features(frames, layout),
            "goal": goal_features(local_goals, poses, layout),
            "velocity": velocity_features(velocities, layout)}


# --------------------------------------------------------------------------- policy


class DrlNavPolicy:
    """DRL-Nav for N robots (implements ``policy_api.Policy``), one batched ONNX call per step.

    ``model``: an ONNX file, or None / "" for ``drl_nav.yaml``'s ``model`` (empty: the shipped
    ``models/drl_nav.onnx``). A missing, unreadable or mismatched file is a ``ModelError``
    naming the expected inputs. ``lidar_overrides`` asks the runner for the paper's sensor.
    """

    name = variants.DRL_NAV.method
    uses_neighbours = variants.DRL_NAV.uses_neighbours
    """DRL-Nav sees other robots only in its scans: the harness computes no neighbours for it."""

    def __init__(self, model: str | Path | None = None, config_path: str | Path | None = None,
                 threads: int = 1) -> None:
        self.config = load_drl_nav_config(config_path)
        self.layout = drl_nav_layout(self.config)
        chosen = model or self.config.model
        self.path = Path(chosen).expanduser() if chosen else shipped_file(MODEL_FILE, "DRL-Nav")
        self.onnx = OnnxPolicy(self.path, self.layout, VARIANT, threads=threads)
        self.lidar_overrides = drl_nav_lidar_overrides(self.layout)
        self.resampler = ScanResampler(self.layout)
        self.history: ScanHistory | None = None
        self.stats = {"steps": 0, "resampled": False}

    def reset(self, context: EpisodeContext) -> None:
        """New episode: forget the scan history; take the scans' geometry from the context."""
        self.context = context
        self.history = ScanHistory(context.n_robots, self.layout)
        a0, inc, _ = beam_layout(context.lidar)
        self.geometry = (a0, inc, context.lidar.range_min, context.lidar.range_max)
        self.resampler.check(np.zeros(context.lidar.beams), *self.geometry)
        ours = self.layout.lidar
        self.stats["resampled"] = not (
            context.lidar.beams == ours.beams and context.lidar.range_max == ours.range_max
            and math.isclose(context.lidar.fov_deg, ours.fov_deg))

    def act(self, step: StepInput) -> np.ndarray:
        """(N, 2) commands; unusable or inactive robots get (0, 0)."""
        if self.history is None:
            raise RuntimeError("DrlNavPolicy.act() called before reset()")
        n = step.n
        active = np.flatnonzero(np.asarray(step.active, dtype=bool))
        if len(active):
            scans = np.asarray(step.scans, dtype=np.float32)[active]
            self.history.push(self.resampler(scans, *self.geometry), active)
        robots = np.flatnonzero(usable_robots(step))
        cmds = np.zeros((n, 2))
        if len(robots):
            obs = drl_nav_observation(self.layout, self.history.frames[robots],
                                      np.asarray(step.poses)[robots],
                                      np.asarray(step.velocities)[robots],
                                      np.asarray(step.targets)[robots])
            cmds[robots] = action_to_command(self.onnx(obs), self.layout)
        self.stats["steps"] += 1
        return finalize_commands(cmds, step, self.context.robot)


__all__ = ["LAYOUT_VERSION", "MODEL_FILE", "VARIANT", "DrlNavConfig", "DrlNavLayout",
           "DrlNavPolicy", "drl_nav_layout", "drl_nav_lidar_overrides", "drl_nav_observation",
           "load_drl_nav_config"]

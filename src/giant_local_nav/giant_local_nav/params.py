"""The local navigation parameters: ``config/local_nav.yaml`` plus the shared robot constants.

``local_nav.yaml`` is the node's ROS parameter file and, read here, the defaults of the cores
(observation builder, policy, benchmark, training), so a value lives in exactly one place.
Robot limits, LiDAR geometry and the horizon H are taken from ``robot.yaml`` through
``giant_common.robot.shared_params`` instead of being repeated.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from giant_common.config import ConfigError, config_dir, ros_parameters
from giant_local_nav.recovery import RecoverySettings
from giant_local_nav.variants import GIANT_VARIANTS, NODE_NEIGHBOUR_SOURCES, check_variant

NODE_NAME = "local_nav_node"

VARIANTS = GIANT_VARIANTS
"""The variants the node runs (``variants.TABLE``): the full model and its two ablations."""
NEIGHBOUR_SOURCES = NODE_NEIGHBOUR_SOURCES


@dataclass(frozen=True)
class LocalNavParams:
    """Everything in ``config/local_nav.yaml`` (``local_nav_node.ros__parameters``)."""

    variant: str
    model: str
    num_robots: int
    neighbour_source: str
    stale_timeout_s: float
    batch_window_s: float
    onnx_threads: int
    arrival_margin_m: float
    goal_hysteresis_m: float
    goal_distance_clip: float
    max_neighbours: int
    plan_goal_tolerance_m: float
    max_plan_distance_m: float
    max_nan_fraction: float
    warn_throttle_s: float
    sync_inputs: bool
    sync_timeout_s: float
    diagnostics_period_s: float
    safety: bool                  # safety.enabled: the safety layer (giant_local_nav.safety)
    shield_margin_m: float
    shield_horizon_s: float
    shield_previous_scan: bool
    shield_edge_extension_m: float
    patience_s: tuple[float, float]
    retreat_speed: float
    retreat_s: float
    wait_s: tuple[float, float]
    progress_s: float
    progress_radius_m: float
    seed: int

    def recovery_settings(self) -> RecoverySettings:
        """``recovery.*`` as the recovery's settings (ConfigError naming a bad key)."""
        try:
            return RecoverySettings(patience_s=self.patience_s,
                                    retreat_speed=self.retreat_speed,
                                    retreat_s=self.retreat_s, wait_s=self.wait_s,
                                    progress_s=self.progress_s,
                                    progress_radius=self.progress_radius_m)
        except ValueError as e:
            raise ConfigError(f"local_nav.yaml recovery.*: {e}") from e

    def stop_distance(self, goal_tolerance: float) -> float:
        """Odometry distance to the goal at which a robot stops: the simulator's (true-centre)
        ``goal_tolerance`` minus the odometry error margin, so a noisy reading can never park a
        robot that is not counted as arrived."""
        d = float(goal_tolerance) - self.arrival_margin_m
        if not d > 0.0:
            raise ConfigError(f"arrival_margin_m ({self.arrival_margin_m}) must be smaller "
                              f"than episode.goal_tolerance ({goal_tolerance})")
        return d

    def __post_init__(self) -> None:
        check_variant(self.variant)
        if self.neighbour_source not in NEIGHBOUR_SOURCES:
            raise ConfigError(f"neighbour_source must be one of {NEIGHBOUR_SOURCES}, "
                              f"got {self.neighbour_source!r}")
        if self.stale_timeout_s <= 0.0:
            raise ConfigError(f"stale_timeout_s must be > 0, got {self.stale_timeout_s}")
        if self.batch_window_s < 0.0:
            raise ConfigError(f"batch_window_s must be >= 0, got {self.batch_window_s}")
        if self.arrival_margin_m < 0.0:
            raise ConfigError(f"arrival_margin_m must be >= 0, got {self.arrival_margin_m}")
        if self.goal_hysteresis_m < 0.0:
            raise ConfigError(f"goal_hysteresis_m must be >= 0, got {self.goal_hysteresis_m}")
        if self.onnx_threads < 1:
            raise ConfigError(f"onnx_threads must be >= 1, got {self.onnx_threads}")
        if self.goal_distance_clip <= 0.0:
            raise ConfigError("observation.goal_distance_clip must be > 0, got "
                              f"{self.goal_distance_clip}")
        if self.max_neighbours < 1:
            raise ConfigError(f"observation.max_neighbours must be >= 1, got {self.max_neighbours}")
        if not self.plan_goal_tolerance_m > 0.0:
            raise ConfigError("plan_goal_tolerance_m must be > 0, got "
                              f"{self.plan_goal_tolerance_m}")
        if not self.max_plan_distance_m > 0.0:
            raise ConfigError(f"max_plan_distance_m must be > 0, got {self.max_plan_distance_m}")
        if not 0.0 <= self.max_nan_fraction <= 1.0:
            raise ConfigError(f"max_nan_fraction must be in [0, 1], got {self.max_nan_fraction}")
        if not self.warn_throttle_s >= 0.0:
            raise ConfigError(f"warn_throttle_s must be >= 0, got {self.warn_throttle_s}")
        if not self.sync_timeout_s > 0.0:
            raise ConfigError(f"sync_timeout_s must be > 0, got {self.sync_timeout_s}")
        if not self.diagnostics_period_s > 0.0:
            raise ConfigError(f"diagnostics_period_s must be > 0, got "
                              f"{self.diagnostics_period_s}")
        if not self.shield_margin_m >= 0.0:
            raise ConfigError(f"safety.shield_margin_m must be >= 0, got {self.shield_margin_m}")
        if not self.shield_horizon_s > 0.0:
            raise ConfigError(f"safety.shield_horizon_s must be > 0, got "
                              f"{self.shield_horizon_s}")
        if not self.shield_edge_extension_m >= 0.0:
            raise ConfigError(f"safety.shield_edge_extension_m must be >= 0, got "
                              f"{self.shield_edge_extension_m}")
        self.recovery_settings()           # checks recovery.* (names the key)


def boolean(value: Any) -> bool:
    """A YAML/ROS boolean; anything else is an error (bool("false") would be True)."""
    if isinstance(value, bool):
        return value
    raise TypeError(f"expected true or false, got {value!r}")


def interval(value: Any) -> tuple[float, float]:
    """A [low, high] pair of numbers (a ROS double array of two)."""
    pair = tuple(float(v) for v in value)
    if len(pair) != 2:
        raise ValueError(f"expected [low, high], got {value!r}")
    return pair  # type: ignore[return-value]


def default_path() -> Path:
    """``local_nav.yaml`` in the workspace's config directory (``$GIANT_CONFIG_DIR`` first)."""
    return config_dir() / "local_nav.yaml"


def from_block(block: dict[str, Any], source: str = "local_nav.yaml") -> LocalNavParams:
    """Build the parameters from a ``ros__parameters`` mapping (nested or ROS-dotted keys)."""
    flat: dict[str, Any] = {}
    for key, value in block.items():
        if isinstance(value, dict):
            flat.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            flat[key] = value
    names = {
        "variant": str, "model": str, "num_robots": int, "neighbour_source": str,
        "stale_timeout_s": float, "batch_window_s": float, "onnx_threads": int,
        "arrival_margin_m": float, "goal_hysteresis_m": float,
        "observation.goal_distance_clip": float, "observation.max_neighbours": int,
        "plan_goal_tolerance_m": float, "max_plan_distance_m": float,
        "max_nan_fraction": float, "warn_throttle_s": float,
        "sync_inputs": boolean, "sync_timeout_s": float, "diagnostics_period_s": float,
        "safety.enabled": boolean, "safety.shield_margin_m": float,
        "safety.shield_horizon_s": float, "safety.shield_previous_scan": boolean,
        "safety.shield_edge_extension_m": float,
        "recovery.patience_s": interval, "recovery.retreat_speed": float,
        "recovery.retreat_s": float, "recovery.wait_s": interval,
        "recovery.progress_s": float, "recovery.progress_radius_m": float, "recovery.seed": int,
    }
    rename = {"safety.enabled": "safety"}
    kwargs: dict[str, Any] = {}
    for name, typ in names.items():
        if name not in flat:
            raise ConfigError(f"{source}: missing parameter '{name}'")
        try:
            kwargs[rename.get(name, name.split(".")[-1])] = typ(flat[name])
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{source}: parameter '{name}' must be {typ.__name__}, "
                              f"got {flat[name]!r}") from e
    return LocalNavParams(**kwargs)


@lru_cache(maxsize=8)
def local_nav_params(path: str | os.PathLike | None = None) -> LocalNavParams:
    """Load (cached) ``config/local_nav.yaml`` or the given file."""
    p = Path(path) if path else default_path()
    return from_block(ros_parameters(p, NODE_NAME), str(p))

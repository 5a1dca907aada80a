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

from giant_common.config import (
    FINITE_NON_NEGATIVE,
    NON_NEGATIVE,
    POSITIVE,
    Checked,
    ConfigError,
    choice,
    config_dir,
    from_params,
    in_range,
    message,
    param,
    ros_parameters,
)
from giant_local_nav.recovery import RecoverySettings
from giant_local_nav.variants import GIANT_VARIANTS, NODE_NEIGHBOUR_SOURCES

NODE_NAME = "local_nav_node"

VARIANTS = GIANT_VARIANTS
"""The variants the node runs (``variants.TABLE``): the full model and its two ablations."""
NEIGHBOUR_SOURCES = NODE_NEIGHBOUR_SOURCES


@dataclass(frozen=True)
class LocalNavParams(Checked):
    """Everything in ``config/local_nav.yaml`` (``local_nav_node.ros__parameters``).

    The one list of the node's parameters: each field's ROS name (``param(ros=...)``, else the
    field name) is what the node declares and what this file sets; meanings are in the YAML.
    """

    variant: str = param(check=choice(*VARIANTS))
    model: str = param(note="'' = the shipped model of the variant")
    neighbour_source: str = param(check=choice(*NEIGHBOUR_SOURCES))
    stale_timeout_s: float = param(check=POSITIVE)
    batch_window_s: float = param(check=NON_NEGATIVE)
    onnx_threads: int = param(check=in_range(1))
    arrival_margin_m: float = param(check=NON_NEGATIVE)
    goal_hysteresis_m: float = param(check=NON_NEGATIVE)
    goal_distance_clip: float = param(ros="observation.goal_distance_clip", check=POSITIVE)
    max_neighbours: int = param(ros="observation.max_neighbours", check=in_range(1))
    plan_goal_tolerance_m: float = param(check=POSITIVE)
    max_plan_distance_m: float = param(check=POSITIVE)
    max_nan_fraction: float = param(check=in_range(0.0, 1.0))
    warn_throttle_s: float = param(check=FINITE_NON_NEGATIVE)
    sync_inputs: bool = param()
    sync_timeout_s: float = param(check=POSITIVE)
    diagnostics_period_s: float = param(check=POSITIVE)
    safety: bool = param(ros="safety.enabled")   # the safety layer (giant_local_nav.safety)
    shield_margin_m: float = param(ros="safety.shield_margin_m", check=NON_NEGATIVE)
    shield_horizon_s: float = param(ros="safety.shield_horizon_s", check=POSITIVE)
    shield_previous_scan: bool = param(ros="safety.shield_previous_scan")
    shield_edge_extension_m: float = param(ros="safety.shield_edge_extension_m",
                                           check=NON_NEGATIVE)
    patience_s: tuple[float, float] = param(ros="recovery.patience_s")
    retreat_speed: float = param(ros="recovery.retreat_speed")
    retreat_s: float = param(ros="recovery.retreat_s")
    wait_s: tuple[float, float] = param(ros="recovery.wait_s")
    progress_s: float = param(ros="recovery.progress_s")
    progress_radius_m: float = param(ros="recovery.progress_radius_m", note=".inf = off")
    seed: int = param(ros="recovery.seed", note="-1 = fresh OS entropy")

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
            raise ConfigError(message("arrival_margin_m", "smaller than episode.goal_tolerance "
                                      f"({goal_tolerance})", self.arrival_margin_m))
        return d

    def __post_init__(self) -> None:
        super().__post_init__()
        self.recovery_settings()           # checks recovery.* (names the key)


def default_path() -> Path:
    """``local_nav.yaml`` in the workspace's config directory (``$GIANT_CONFIG_DIR`` first)."""
    return config_dir() / "local_nav.yaml"


def from_block(block: dict[str, Any], source: str = "local_nav.yaml") -> LocalNavParams:
    """Build the parameters from a ``ros__parameters`` mapping (nested or ROS-dotted keys);
    names of other readers (robot.yaml's constants a node also declares) are left to them."""
    return from_params(LocalNavParams, block, source, unknown="ignore")


@lru_cache(maxsize=8)
def local_nav_params(path: str | os.PathLike | None = None) -> LocalNavParams:
    """Load (cached) ``config/local_nav.yaml`` or the given file (unknown names are errors)."""
    p = Path(path) if path else default_path()
    return from_params(LocalNavParams, ros_parameters(p, NODE_NAME), str(p))

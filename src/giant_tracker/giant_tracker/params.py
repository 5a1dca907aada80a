"""The tracker's tunables, loaded from ``config/tracker.yaml`` (plus the sensor model from
``config/robot.yaml``).

One file is both the core's defaults and the node's ``--params-file``, so a value lives in
exactly one place. The LiDAR noise, the odometry noise and the fleet's robot radius are
robot.yaml's (read through ``giant_common.robot``) rather than repeated: under the ROS names
``noise.*`` and ``robot.radius`` they reach the node from the same file when the bringup
passes it as a parameter file, as it does for every node.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from giant_common.robot import shared_params

from giant_common.config import (
    FINITE_NON_NEGATIVE,
    FINITE_POSITIVE,
    Checked,
    ConfigError,
    config_dir,
    flatten,
    from_params,
    in_range,
    need,
    param,
    ros_parameters,
    to_params,
)
from giant_common.config import with_overrides as _with_overrides

__all__ = ["ConfigError", "TrackerParams", "flat_params", "load_params", "with_overrides"]

PACKAGE = "giant_tracker"
NODE_NAME = "tracker_node"
POS = FINITE_POSITIVE
NON_NEG = FINITE_NON_NEGATIVE
UNIT = in_range(0.0, 1.0, lo_open=True)          # (0, 1]
OPEN_UNIT = in_range(0.0, 1.0, lo_open=True, hi_open=True)


@dataclass(frozen=True)
class NodeParams(Checked):
    """ROS adapter settings (unused by the core)."""

    use_map: bool
    map_topic: str
    odom_max_age_s: float = param(check=POS)
    warn_throttle_s: float = param(check=NON_NEG)
    marker_height_m: float = param(check=POS)
    max_map_cells: int = param(check=NON_NEG, note="0 = no limit")


@dataclass(frozen=True)
class ScanParams(Checked):
    """Which returns of a scan are used."""

    max_range_m: float = param(check=NON_NEG, note="0: the scan's own range_max")
    no_return_margin_m: float = param(check=NON_NEG)


@dataclass(frozen=True)
class EgoParams(Checked):
    """Fusion of the odometry pose with its twist, and reset detection."""

    filter: bool
    heading_sigma_rad: float = param(check=NON_NEG)
    jump_m: float = param(check=POS)
    jump_rad: float = param(check=POS)
    max_gap_s: float = param(check=POS)


@dataclass(frozen=True)
class SegmentationParams(Checked):
    """Splitting a scan into clusters of neighbouring returns."""

    gap_m: float = param(check=POS)
    gap_range_frac: float = param(check=NON_NEG)
    min_points: int = param(check=in_range(1))
    min_points_birth: int = param(check=in_range(1))
    max_extent_m: float = param(check=POS)
    disc_centre: bool = param()
    split_reach_m: float = param(check=POS)

    def __post_init__(self) -> None:
        super().__post_init__()
        need(self.min_points_birth >= self.min_points, "segmentation.min_points_birth",
             f"an integer >= segmentation.min_points ({self.min_points})",
             self.min_points_birth)


@dataclass(frozen=True)
class BackgroundParams(Checked):
    """Static background: map tolerance, cluster ICP and the accumulated static map."""

    point_tol_m: float = param(check=POS)
    point_tol_range_frac: float = param(check=NON_NEG)
    static_fraction: float = param(check=UNIT)
    icp_iterations: int = param(check=in_range(0))
    icp_max_shift_m: float = param(check=NON_NEG)
    icp_max_rot_rad: float = param(check=NON_NEG)
    icp_inlier_m: float = param(check=POS)
    occupied_threshold: int = param(check=in_range(1, 100))
    accum_resolution_m: float = param(check=POS)
    accum_min_hits: float = param(check=POS)
    accum_half_life_s: float = param(check=POS)
    accum_grid_m: float = param(check=POS)
    accum_static_share: float = param(check=UNIT)
    free_margin_m: float = param(check=NON_NEG)
    free_min_count: float = param(check=POS)
    free_max_static_hits: float = param(check=POS)


@dataclass(frozen=True)
class KalmanParams(Checked):
    """Two-mode IMM of coordinated-turn Kalman filters (x, y, vx, vy, omega) per track."""

    accel_sigma: float = param(check=POS)
    omega_accel_sigma: float = param(check=NON_NEG)
    manoeuvre_accel_sigma: float = param(check=POS)
    manoeuvre_omega_accel_sigma: float = param(check=NON_NEG)
    p_manoeuvre_start: float = param(check=OPEN_UNIT)
    p_manoeuvre_end: float = param(check=OPEN_UNIT)
    omega_max: float = param(check=POS)
    init_vel_sigma: float = param(check=POS)
    init_omega_sigma: float = param(check=NON_NEG)
    meas_floor_m: float = param(check=POS)


@dataclass(frozen=True)
class AssociationParams(Checked):
    """Gating of cluster-to-track assignments."""

    gate_chi2: float = param(check=POS)
    gate_max_m: float = param(check=POS)


@dataclass(frozen=True)
class LifecycleParams(Checked):
    """Birth, death and publication of tracks."""

    confirm_hits: int = param(check=in_range(1))
    tentative_timeout_s: float = param(check=POS)
    confirmed_timeout_s: float = param(check=POS)
    output_max_coast_s: float = param(check=NON_NEG)
    min_displacement_m: float = param(check=NON_NEG)
    require_motion_with_map: bool = param()
    merge_distance_m: float = param(check=NON_NEG)
    free_space_hits: int = param(check=in_range(0))
    require_disc_shape: bool = param()
    max_disc_misfit: float = param(check=POS)


@dataclass(frozen=True)
class SensorModel(Checked):
    """Noise of what the robot observes and the fleet's size, from config/robot.yaml.

    lidar_sigma_frac: Gaussian range noise as a fraction of the range. position_m and
    velocity_mps: half-widths of the uniform noise on the odometry pose and twist.
    robot_radius: radius of the fleet's disc robots (the objects most worth tracking).
    """

    lidar_sigma_frac: float = param(ros="noise.lidar_sigma_frac", check=NON_NEG)
    position_m: float = param(ros="noise.position_m", check=NON_NEG)
    velocity_mps: float = param(ros="noise.velocity_mps", check=NON_NEG)
    robot_radius: float = param(ros="robot.radius", check=POS)


@dataclass(frozen=True)
class TrackerParams:
    """Everything the tracker core and node are tuned by (sections as in tracker.yaml; the
    sensor model under robot.yaml's names)."""

    node: NodeParams
    scan: ScanParams
    ego: EgoParams
    segmentation: SegmentationParams
    background: BackgroundParams
    kalman: KalmanParams
    association: AssociationParams
    lifecycle: LifecycleParams
    sensor: SensorModel = param(ros="")


def sensor_values(robot_path: str | os.PathLike | None = None) -> dict[str, Any]:
    """robot.yaml's noise and radius under their ROS names (those of ``SensorModel``)."""
    sp = shared_params(str(robot_path) if robot_path else None)
    return {"noise.lidar_sigma_frac": sp.noise.lidar_sigma_frac,
            "noise.position_m": sp.noise.position_m,
            "noise.velocity_mps": sp.noise.velocity_mps,
            "robot.radius": sp.robot.radius}


def load_params(path: str | os.PathLike | None = None,
                robot_path: str | os.PathLike | None = None,
                overrides: Mapping[str, Any] | None = None) -> TrackerParams:
    """Read tracker.yaml and robot.yaml (default: from :func:`config_dir`), then apply
    ``overrides`` given by dotted ROS name (``kalman.accel_sigma``, ``noise.position_m``)."""
    p = Path(path) if path else config_dir() / "tracker.yaml"
    rp = Path(robot_path) if robot_path else p.parent / "robot.yaml"
    values = flatten(ros_parameters(p, NODE_NAME))
    sensor = set(sensor_values(rp)) & set(values)
    if sensor:
        raise ConfigError(f"{p}: {sorted(sensor)} are robot.yaml's; not repeated here")
    values.update(sensor_values(rp))
    params = from_params(TrackerParams, values, str(p))
    return with_overrides(params, overrides) if overrides else params


def flat_params(params: TrackerParams) -> dict[str, Any]:
    """Every parameter by its dotted ROS name, e.g. for declaring them on a node."""
    return to_params(params)


def with_overrides(params: TrackerParams, overrides: Mapping[str, Any],
                   source: str = f"{NODE_NAME} parameters") -> TrackerParams:
    """A copy of ``params`` with values replaced by dotted name; unknown names are errors."""
    return _with_overrides(params, overrides, source)

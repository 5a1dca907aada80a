"""The tracker's tunables, loaded from ``config/tracker.yaml`` (plus the sensor model from
``config/robot.yaml``).

One file is both the core's defaults and the node's ``--params-file``, so a value lives in
exactly one place. giant_tracker depends on no other package of the workspace, hence this
small loader of its own instead of giant_sim's. The LiDAR noise, the odometry noise and the
fleet's robot radius are read from ``robot.yaml`` (its ``/**`` block) rather than repeated:
under the ROS names ``noise.*`` and ``robot.radius`` they reach the node from the same file
when the bringup passes it as a parameter file, as it does for every node.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, get_type_hints

import yaml

from giant_common.config import config_dir  # noqa: E402

PACKAGE = "giant_tracker"
NODE_NAME = "tracker_node"


class ConfigError(ValueError):
    """A configuration file or parameter is missing or malformed; the message names it."""




def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ConfigError(f"{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class NodeParams:
    """ROS adapter settings (unused by the core)."""

    use_map: bool
    map_topic: str
    odom_max_age_s: float
    warn_throttle_s: float
    marker_height_m: float
    max_map_cells: int

    def __post_init__(self) -> None:
        _positive("node.odom_max_age_s", self.odom_max_age_s)
        _non_negative("node.max_map_cells", self.max_map_cells)
        _non_negative("node.warn_throttle_s", self.warn_throttle_s)
        _positive("node.marker_height_m", self.marker_height_m)


@dataclass(frozen=True)
class ScanParams:
    """Which returns of a scan are used."""

    max_range_m: float
    no_return_margin_m: float

    def __post_init__(self) -> None:
        _non_negative("scan.max_range_m", self.max_range_m)
        _non_negative("scan.no_return_margin_m", self.no_return_margin_m)


@dataclass(frozen=True)
class EgoParams:
    """Fusion of the odometry pose with its twist, and reset detection."""

    filter: bool
    heading_sigma_rad: float
    jump_m: float
    jump_rad: float
    max_gap_s: float

    def __post_init__(self) -> None:
        _non_negative("ego.heading_sigma_rad", self.heading_sigma_rad)
        _positive("ego.jump_m", self.jump_m)
        _positive("ego.jump_rad", self.jump_rad)
        _positive("ego.max_gap_s", self.max_gap_s)


@dataclass(frozen=True)
class SegmentationParams:
    """Splitting a scan into clusters of neighbouring returns."""

    gap_m: float
    gap_range_frac: float
    min_points: int
    min_points_birth: int
    max_extent_m: float
    disc_centre: bool
    split_reach_m: float

    def __post_init__(self) -> None:
        _positive("segmentation.gap_m", self.gap_m)
        _non_negative("segmentation.gap_range_frac", self.gap_range_frac)
        if self.min_points < 1:
            raise ConfigError(f"segmentation.min_points must be >= 1, got {self.min_points}")
        if self.min_points_birth < self.min_points:
            raise ConfigError("segmentation.min_points_birth must be >= segmentation.min_points,"
                              f" got {self.min_points_birth} < {self.min_points}")
        _positive("segmentation.max_extent_m", self.max_extent_m)
        _positive("segmentation.split_reach_m", self.split_reach_m)


@dataclass(frozen=True)
class BackgroundParams:
    """Static background: map tolerance, cluster ICP and the accumulated static map."""

    point_tol_m: float
    point_tol_range_frac: float
    static_fraction: float
    icp_iterations: int
    icp_max_shift_m: float
    icp_max_rot_rad: float
    icp_inlier_m: float
    occupied_threshold: int
    accum_resolution_m: float
    accum_min_hits: float
    accum_half_life_s: float
    accum_grid_m: float
    accum_static_share: float
    free_margin_m: float
    free_min_count: float
    free_max_static_hits: float

    def __post_init__(self) -> None:
        _positive("background.point_tol_m", self.point_tol_m)
        _non_negative("background.point_tol_range_frac", self.point_tol_range_frac)
        if not 0.0 < self.static_fraction <= 1.0:
            raise ConfigError("background.static_fraction must be in (0, 1], got "
                              f"{self.static_fraction}")
        if self.icp_iterations < 0:
            raise ConfigError(f"background.icp_iterations must be >= 0, got {self.icp_iterations}")
        _non_negative("background.icp_max_shift_m", self.icp_max_shift_m)
        _non_negative("background.icp_max_rot_rad", self.icp_max_rot_rad)
        _positive("background.icp_inlier_m", self.icp_inlier_m)
        if not 1 <= self.occupied_threshold <= 100:
            raise ConfigError("background.occupied_threshold must be in [1, 100], got "
                              f"{self.occupied_threshold}")
        _positive("background.accum_resolution_m", self.accum_resolution_m)
        _positive("background.accum_min_hits", self.accum_min_hits)
        _positive("background.accum_half_life_s", self.accum_half_life_s)
        _positive("background.accum_grid_m", self.accum_grid_m)
        if not 0.0 < self.accum_static_share <= 1.0:
            raise ConfigError("background.accum_static_share must be in (0, 1], got "
                              f"{self.accum_static_share}")
        _non_negative("background.free_margin_m", self.free_margin_m)
        _positive("background.free_min_count", self.free_min_count)
        _positive("background.free_max_static_hits", self.free_max_static_hits)


@dataclass(frozen=True)
class KalmanParams:
    """Two-mode IMM of coordinated-turn Kalman filters (x, y, vx, vy, omega) per track."""

    accel_sigma: float
    omega_accel_sigma: float
    manoeuvre_accel_sigma: float
    manoeuvre_omega_accel_sigma: float
    p_manoeuvre_start: float
    p_manoeuvre_end: float
    omega_max: float
    init_vel_sigma: float
    init_omega_sigma: float
    meas_floor_m: float

    def __post_init__(self) -> None:
        for name in ("accel_sigma", "manoeuvre_accel_sigma", "omega_max", "init_vel_sigma",
                     "meas_floor_m"):
            _positive(f"kalman.{name}", getattr(self, name))
        for name in ("omega_accel_sigma", "manoeuvre_omega_accel_sigma", "init_omega_sigma"):
            _non_negative(f"kalman.{name}", getattr(self, name))
        for name in ("p_manoeuvre_start", "p_manoeuvre_end"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ConfigError(f"kalman.{name} must be in (0, 1), got {getattr(self, name)}")


@dataclass(frozen=True)
class AssociationParams:
    """Gating of cluster-to-track assignments."""

    gate_chi2: float
    gate_max_m: float

    def __post_init__(self) -> None:
        _positive("association.gate_chi2", self.gate_chi2)
        _positive("association.gate_max_m", self.gate_max_m)


@dataclass(frozen=True)
class LifecycleParams:
    """Birth, death and publication of tracks."""

    confirm_hits: int
    tentative_timeout_s: float
    confirmed_timeout_s: float
    output_max_coast_s: float
    min_displacement_m: float
    require_motion_with_map: bool
    merge_distance_m: float
    free_space_hits: int
    require_disc_shape: bool
    max_disc_misfit: float

    def __post_init__(self) -> None:
        if self.confirm_hits < 1:
            raise ConfigError(f"lifecycle.confirm_hits must be >= 1, got {self.confirm_hits}")
        _positive("lifecycle.tentative_timeout_s", self.tentative_timeout_s)
        _positive("lifecycle.confirmed_timeout_s", self.confirmed_timeout_s)
        _non_negative("lifecycle.output_max_coast_s", self.output_max_coast_s)
        _non_negative("lifecycle.min_displacement_m", self.min_displacement_m)
        _non_negative("lifecycle.merge_distance_m", self.merge_distance_m)
        if self.free_space_hits < 0:
            raise ConfigError(f"lifecycle.free_space_hits must be >= 0, got {self.free_space_hits}")
        _positive("lifecycle.max_disc_misfit", self.max_disc_misfit)


@dataclass(frozen=True)
class SensorModel:
    """Noise of what the robot observes and the fleet's size, from config/robot.yaml.

    lidar_sigma_frac: Gaussian range noise as a fraction of the range. position_m and
    velocity_mps: half-widths of the uniform noise on the odometry pose and twist.
    robot_radius: radius of the fleet's disc robots (the objects most worth tracking).
    """

    lidar_sigma_frac: float
    position_m: float
    velocity_mps: float
    robot_radius: float

    def __post_init__(self) -> None:
        _non_negative("noise.lidar_sigma_frac", self.lidar_sigma_frac)
        _non_negative("noise.position_m", self.position_m)
        _non_negative("noise.velocity_mps", self.velocity_mps)
        _positive("robot.radius", self.robot_radius)


@dataclass(frozen=True)
class TrackerParams:
    """Everything the tracker core and node are tuned by."""

    node: NodeParams
    scan: ScanParams
    ego: EgoParams
    segmentation: SegmentationParams
    background: BackgroundParams
    kalman: KalmanParams
    association: AssociationParams
    lifecycle: LifecycleParams
    sensor: SensorModel


# ROS names of the sensor model: those of config/robot.yaml.
SENSOR_KEYS = {
    "noise.lidar_sigma_frac": "lidar_sigma_frac",
    "noise.position_m": "position_m",
    "noise.velocity_mps": "velocity_mps",
    "robot.radius": "robot_radius",
}


def _coerce(name: str, value: Any, typ: type) -> Any:
    """Check one parameter value against its declared type (ints are accepted as floats)."""
    if typ is bool:
        if isinstance(value, bool):
            return value
    elif typ is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif typ is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif typ is str and isinstance(value, str):
        return value
    raise ConfigError(f"parameter {name} must be of type {typ.__name__}, got {value!r}")


def _section(cls: type, block: Any, prefix: str, source: str) -> Any:
    """Build one dataclass section from a mapping, naming any missing or unknown key."""
    if not isinstance(block, Mapping):
        raise ConfigError(f"{source}: '{prefix}' must be a mapping, got {block!r}")
    hints = get_type_hints(cls)
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(block) - set(names))
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {[prefix + '.' + k for k in unknown]};"
                          f" accepted: {names}")
    missing = [n for n in names if n not in block]
    if missing:
        raise ConfigError(f"{source}: missing key(s) {[prefix + '.' + k for k in missing]}")
    return cls(**{n: _coerce(f"{prefix}.{n}", block[n], hints[n]) for n in names})


def _ros_block(path: Path, node: str) -> dict[str, Any]:
    try:
        with path.open() as f:
            doc = yaml.safe_load(f)
    except FileNotFoundError as e:
        raise ConfigError(f"{path}: file not found") from e
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: malformed YAML: {e}") from e
    try:
        block = doc[node]["ros__parameters"]
    except (TypeError, KeyError) as e:
        raise ConfigError(f"{path}: expected '{node}: ros__parameters:' at the top level") from e
    if not isinstance(block, dict):
        raise ConfigError(f"{path}: '{node}.ros__parameters' must be a mapping")
    return block


def _sensor_from_robot_yaml(path: Path) -> SensorModel:
    block = _ros_block(path, "/**")
    try:
        noise, robot = block["noise"], block["robot"]
        return SensorModel(lidar_sigma_frac=_coerce("noise.lidar_sigma_frac",
                                                    noise["lidar_sigma_frac"], float),
                           position_m=_coerce("noise.position_m", noise["position_m"], float),
                           velocity_mps=_coerce("noise.velocity_mps", noise["velocity_mps"], float),
                           robot_radius=_coerce("robot.radius", robot["radius"], float))
    except (KeyError, TypeError) as e:
        raise ConfigError(f"{path}: needs noise.lidar_sigma_frac, noise.position_m,"
                          f" noise.velocity_mps and robot.radius ({e})") from e


def load_params(path: str | os.PathLike | None = None,
                robot_path: str | os.PathLike | None = None,
                overrides: Mapping[str, Any] | None = None) -> TrackerParams:
    """Read tracker.yaml and robot.yaml (default: from :func:`config_dir`), then apply
    ``overrides`` given by dotted ROS name (``kalman.accel_sigma``, ``noise.position_m``)."""
    p = Path(path) if path else config_dir() / "tracker.yaml"
    rp = Path(robot_path) if robot_path else p.parent / "robot.yaml"
    block = _ros_block(p, NODE_NAME)
    hints = get_type_hints(TrackerParams)
    sections = {}
    for f in fields(TrackerParams):
        if f.name == "sensor":
            continue
        if f.name not in block:
            raise ConfigError(f"{p}: missing section '{f.name}'")
        sections[f.name] = _section(hints[f.name], block[f.name], f.name, str(p))
    unknown = sorted(set(block) - set(sections))
    if unknown:
        raise ConfigError(f"{p}: unknown section(s) {unknown}; accepted: {sorted(sections)}")
    params = TrackerParams(sensor=_sensor_from_robot_yaml(rp), **sections)
    return with_overrides(params, overrides) if overrides else params


def flat_params(params: TrackerParams) -> dict[str, Any]:
    """Every parameter by its dotted ROS name, e.g. for declaring them on a node."""
    out: dict[str, Any] = {}
    for f in fields(TrackerParams):
        sec = getattr(params, f.name)
        if f.name == "sensor":
            for ros_name, attr in SENSOR_KEYS.items():
                out[ros_name] = getattr(sec, attr)
            continue
        for g in fields(sec):
            out[f"{f.name}.{g.name}"] = getattr(sec, g.name)
    return out


def with_overrides(params: TrackerParams, overrides: Mapping[str, Any]) -> TrackerParams:
    """A copy of ``params`` with values replaced by dotted name; unknown names are errors."""
    known = flat_params(params)
    unknown = sorted(set(overrides) - set(known))
    if unknown:
        raise ConfigError(f"unknown tracker parameter(s) {unknown}; accepted: {sorted(known)}")
    hints = get_type_hints(TrackerParams)
    new = {}
    for f in fields(TrackerParams):
        sec = getattr(params, f.name)
        sec_hints = get_type_hints(hints[f.name])
        changes = {}
        for name, value in overrides.items():
            if f.name == "sensor" and name in SENSOR_KEYS:
                attr = SENSOR_KEYS[name]
                changes[attr] = _coerce(name, value, sec_hints[attr])
            elif name.startswith(f.name + "."):
                attr = name[len(f.name) + 1:]
                changes[attr] = _coerce(name, value, sec_hints[attr])
        new[f.name] = dataclasses.replace(sec, **changes) if changes else sec
    return TrackerParams(**new)

"""Locating and reading the workspace's YAML configuration (the one source of every constant).

The same files are ROS 2 parameter files (``<node>: ros__parameters: {...}``) and the cores'
defaults, so a value is changed in exactly one place. They are found, in order, in
``$GIANT_CONFIG_DIR``, next to the source tree (editable install, the package's ``config``
symlink) and in the colcon install's ``share/giant_sim/config``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

PACKAGE = "giant_sim"


class ConfigError(ValueError):
    """A configuration file is missing or malformed; the message names the file and key."""


def config_dir() -> Path:
    """Directory holding the workspace's YAML configuration."""
    env = os.environ.get("GIANT_CONFIG_DIR")
    here = Path(__file__).resolve()
    candidates = [Path(env)] if env else []
    candidates += [here.parents[1] / "config"]
    candidates += [p / "share" / PACKAGE / "config" for p in here.parents]
    for c in candidates:
        if (c / "robot.yaml").is_file():
            return c
    raise ConfigError(f"no GIANT config directory found (looked in {[str(c) for c in candidates]});"
                      " set GIANT_CONFIG_DIR")


def load_yaml(path: str | os.PathLike) -> Any:
    """Read a YAML file, turning every failure into a ConfigError naming the file."""
    p = Path(path)
    try:
        with p.open() as f:
            return yaml.safe_load(f)
    except FileNotFoundError as e:
        raise ConfigError(f"{p}: file not found") from e
    except yaml.YAMLError as e:
        raise ConfigError(f"{p}: malformed YAML: {e}") from e


def ros_parameters(path: str | os.PathLike, node: str = "/**") -> dict[str, Any]:
    """The ``ros__parameters`` block of ``node`` in a ROS 2 parameter file."""
    doc = load_yaml(path)
    try:
        block = doc[node]["ros__parameters"]
    except (TypeError, KeyError) as e:
        raise ConfigError(f"{path}: expected '{node}: ros__parameters:' at the top level") from e
    if not isinstance(block, dict):
        raise ConfigError(f"{path}: '{node}.ros__parameters' must be a mapping")
    return block


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> ROS-style dotted names (``robot.radius``)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


@dataclass(frozen=True)
class RobotParams:
    """Kinematic limits and size of the differential-drive disc robot."""

    radius: float
    v_min: float
    v_max: float
    w_max: float
    dt: float


@dataclass(frozen=True)
class LidarParams:
    """A 2-D LiDAR: beam count, field of view and range (per robot; real sensors differ)."""

    beams: int
    fov_deg: float
    range_max: float
    range_min: float = 0.0
    frames: int = 3

    def __post_init__(self) -> None:
        if self.beams < 1:
            raise ConfigError(f"lidar.beams must be >= 1, got {self.beams}")
        if not 0.0 < self.fov_deg <= 360.0:
            raise ConfigError(f"lidar.fov_deg must be in (0, 360], got {self.fov_deg}")
        if self.range_max <= 0.0:
            raise ConfigError(f"lidar.range_max must be > 0, got {self.range_max}")


@dataclass(frozen=True)
class NoiseParams:
    """The paper's observation noise (used when noise is switched on)."""

    lidar_sigma_frac: float
    position_m: float
    velocity_mps: float


@dataclass(frozen=True)
class EpisodeParams:
    """Goal tolerance, time limit and how the running target follows the path."""

    goal_tolerance: float
    max_time_s: float
    path_horizon: int
    path_window: int


@dataclass(frozen=True)
class SharedParams:
    """Everything in ``config/robot.yaml``."""

    robot: RobotParams
    lidar: LidarParams
    noise: NoiseParams
    episode: EpisodeParams


def _section(block: dict[str, Any], name: str, cls: type, path: Path) -> Any:
    try:
        return cls(**block[name])
    except KeyError as e:
        raise ConfigError(f"{path}: missing section '{name}'") from e
    except TypeError as e:
        raise ConfigError(f"{path}: section '{name}': {e}") from e


@lru_cache(maxsize=8)
def shared_params(path: str | None = None) -> SharedParams:
    """Load ``config/robot.yaml`` (cached): the robot, LiDAR, noise and episode constants."""
    p = Path(path) if path else config_dir() / "robot.yaml"
    block = ros_parameters(p)
    return SharedParams(
        robot=_section(block, "robot", RobotParams, p),
        lidar=_section(block, "lidar", LidarParams, p),
        noise=_section(block, "noise", NoiseParams, p),
        episode=_section(block, "episode", EpisodeParams, p),
    )


@dataclass(frozen=True)
class SimParams:
    """``config/sim.yaml``: the simulator node's parameters and the core's defaults."""

    scenario: str = "circle_eval"
    agents: int = 0
    seed: int = 0
    scale: float = 1.0
    noise: bool = True
    substeps: int = 4
    clock_mode: str = "realtime"
    real_time_factor: float = 1.0
    lockstep_timeout_s: float = 1.0
    lockstep_republish_s: float = 0.2
    cmd_timeout_s: float = 0.5
    map_resolution: float = 0.05
    no_return: str = "inf"
    publish_ground_truth: bool = True
    exit_when_done: bool = False
    warn_throttle_s: float = 2.0
    start_paused: bool = False
    hold_when_done: bool = False
    max_time_s: float = 0.0
    scan_drop_fraction: float = 0.0

    CLOCK_MODES = ("realtime", "lockstep")
    NO_RETURN = ("inf", "max")

    def __post_init__(self) -> None:
        if self.clock_mode not in self.CLOCK_MODES:
            raise ConfigError(f"clock_mode '{self.clock_mode}' invalid; accepted: "
                              f"{list(self.CLOCK_MODES)}")
        if self.no_return not in self.NO_RETURN:
            raise ConfigError(f"no_return '{self.no_return}' invalid; accepted: "
                              f"{list(self.NO_RETURN)}")
        if self.substeps < 1:
            raise ConfigError(f"substeps must be >= 1, got {self.substeps}")
        if self.real_time_factor <= 0:
            raise ConfigError(f"real_time_factor must be > 0, got {self.real_time_factor}")
        if not 0.0 <= self.scan_drop_fraction < 1.0:
            raise ConfigError(f"scan_drop_fraction must be in [0, 1), got "
                              f"{self.scan_drop_fraction}")
        if self.max_time_s < 0:
            raise ConfigError(f"max_time_s must be >= 0 (0: episode.max_time_s of robot.yaml), "
                              f"got {self.max_time_s}")


@lru_cache(maxsize=8)
def sim_params(path: str | None = None) -> SimParams:
    """Load ``config/sim.yaml`` (cached)."""
    p = Path(path) if path else config_dir() / "sim.yaml"
    block = ros_parameters(p, "sim_node")
    try:
        return SimParams(**block)
    except TypeError as e:
        raise ConfigError(f"{p}: {e}") from e

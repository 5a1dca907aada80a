"""The robot constants of ``config/robot.yaml``: size and limits, LiDAR, noise, episode.

Every package reads them from here, so ``robot.yaml`` has one reader.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from giant_common.config import ConfigError, config_dir, ros_parameters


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

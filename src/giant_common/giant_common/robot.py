"""The robot constants of ``config/robot.yaml``: size and limits, LiDAR, noise, episode,
localisation.

Every package reads them from here, so ``robot.yaml`` has one reader.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from giant_common.config import (
    FINITE,
    FINITE_POSITIVE,
    NON_NEGATIVE,
    POSITIVE,
    Checked,
    config_dir,
    in_range,
    load,
    param,
)
from giant_common.localisation import LocalisationParams


@dataclass(frozen=True)
class RobotParams(Checked):
    """Kinematic limits and size of the differential-drive disc robot."""

    radius: float = param(check=POSITIVE)
    v_min: float = param(check=NON_NEGATIVE)
    v_max: float = param(check=POSITIVE)
    w_max: float = param(check=POSITIVE)
    dt: float = param(check=FINITE_POSITIVE)


@dataclass(frozen=True)
class LidarParams(Checked):
    """A 2-D LiDAR: beam count, field of view and range (per robot; real sensors differ)."""

    beams: int = param(check=in_range(1))
    fov_deg: float = param(check=in_range(0.0, 360.0, lo_open=True))
    range_max: float = param(check=POSITIVE)
    range_min: float = param(0.0, check=NON_NEGATIVE)
    frames: int = param(3, check=in_range(1))
    # The sensor's pose in base_link (m, m, rad): giant_common.lidar_mount turns the scans of
    # an off-centre LiDAR into scans about the centre; the simulator raycasts from it.
    mount_x: float = param(0.0, check=FINITE)
    mount_y: float = param(0.0, check=FINITE)
    mount_yaw: float = param(0.0, check=FINITE)


@dataclass(frozen=True)
class NoiseParams(Checked):
    """The paper's observation noise (used when noise is switched on)."""

    lidar_sigma_frac: float = param(check=NON_NEGATIVE)
    position_m: float = param(check=NON_NEGATIVE)
    velocity_mps: float = param(check=NON_NEGATIVE)


@dataclass(frozen=True)
class EpisodeParams(Checked):
    """Goal tolerance, time limit and how the running target follows the path."""

    goal_tolerance: float = param(check=POSITIVE)
    max_time_s: float = param(check=POSITIVE)
    path_horizon: int = param(check=NON_NEGATIVE)
    path_window: int = param(check=NON_NEGATIVE, note="0 = the whole path")


@dataclass(frozen=True)
class SharedParams:
    """Everything in ``config/robot.yaml``."""

    robot: RobotParams
    lidar: LidarParams
    noise: NoiseParams
    episode: EpisodeParams
    localisation: LocalisationParams = param(LocalisationParams())


@lru_cache(maxsize=8)
def shared_params(path: str | None = None) -> SharedParams:
    """Load ``config/robot.yaml`` (cached): the robot, LiDAR, noise and episode constants."""
    return load(SharedParams, Path(path) if path else config_dir() / "robot.yaml")

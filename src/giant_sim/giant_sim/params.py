"""``config/sim.yaml``: the simulator node's parameters and the core's defaults."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from giant_common.config import ConfigError, config_dir, ros_parameters

# sim.yaml sections read by giant_sim.localisation_sim (its own loader)
LOCALISATION_SECTIONS = ("odom_drift", "amcl_pose")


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
    block = {k: v for k, v in block.items() if k not in LOCALISATION_SECTIONS}
    try:
        return SimParams(**block)
    except TypeError as e:
        raise ConfigError(f"{p}: {e}") from e

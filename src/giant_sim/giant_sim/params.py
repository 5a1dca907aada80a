"""``config/sim.yaml``: the simulator node's parameters and the core's defaults."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from giant_common.config import (
    FINITE_NON_NEGATIVE,
    NON_NEGATIVE,
    POSITIVE,
    Checked,
    choice,
    config_dir,
    from_params,
    in_range,
    param,
    ros_parameters,
)

NODE_NAME = "sim_node"
# sim.yaml sections read by giant_sim.localisation_sim (its own loader)
LOCALISATION_SECTIONS = ("odom_drift", "amcl_pose")
CLOCK_MODES = ("realtime", "lockstep")
NO_RETURN = ("inf", "max")


@dataclass(frozen=True)
class SimParams(Checked):
    """``config/sim.yaml``: the simulator node's parameters (meanings there)."""

    scenario: str = "circle_eval"
    agents: int = param(0, check=NON_NEGATIVE, note="0 = the scenario's own count")
    seed: int = 0
    scale: float = param(1.0, check=POSITIVE)
    noise: bool = True
    substeps: int = param(4, check=in_range(1))
    clock_mode: str = param("realtime", check=choice(*CLOCK_MODES))
    real_time_factor: float = param(1.0, check=POSITIVE)
    lockstep_timeout_s: float = param(1.0, check=POSITIVE)
    lockstep_republish_s: float = param(0.2, check=POSITIVE)
    cmd_timeout_s: float = param(0.5, check=NON_NEGATIVE)
    map_resolution: float = param(0.05, check=POSITIVE)
    no_return: str = param("inf", check=choice(*NO_RETURN))
    publish_ground_truth: bool = True
    exit_when_done: bool = False
    warn_throttle_s: float = param(2.0, check=FINITE_NON_NEGATIVE)
    start_paused: bool = False
    hold_when_done: bool = False
    max_time_s: float = param(0.0, check=NON_NEGATIVE,
                              note="0: episode.max_time_s of robot.yaml")
    scan_drop_fraction: float = param(0.0, check=in_range(0.0, 1.0, hi_open=True))


@lru_cache(maxsize=8)
def sim_params(path: str | None = None) -> SimParams:
    """Load ``config/sim.yaml`` (cached)."""
    p = Path(path) if path else config_dir() / "sim.yaml"
    block = {k: v for k, v in ros_parameters(p, NODE_NAME).items()
             if k not in LOCALISATION_SECTIONS}
    return from_params(SimParams, block, str(p))

"""``config/baselines.yaml``: the tunables of the NH-ORCA and GA3C-CADRL baselines.

The file is the single source of the values: the fields have no defaults, so a missing key is
an error as much as a typo or an out-of-range value, and each error names the key and the
accepted values (``giant_common.config``'s loader and wording).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from giant_common.config import (
    NON_NEGATIVE,
    POSITIVE,
    Checked,
    config_dir,
    in_range,
    load,
    need,
    param,
)


@dataclass(frozen=True)
class NhOrcaConfig(Checked):
    """NH-ORCA: see the comments in ``config/baselines.yaml``."""

    tracking_time_s: float = param(check=POSITIVE)
    tracking_error_m: float = param(check=POSITIVE)
    min_tracking_error_m: float = param(check=POSITIVE, note="<= tracking_error_m")
    safety_margin_m: float = param(check=NON_NEGATIVE)
    polygon_samples: int = param(check=in_range(8))
    time_horizon_s: float = param(check=POSITIVE)
    time_horizon_obst_s: float = param(check=POSITIVE)
    neighbor_dist_m: float = param(check=POSITIVE)
    max_neighbors: int = param(check=in_range(1))
    wall_half_thickness_m: float = param(check=POSITIVE)
    disc_sides: int = param(check=in_range(3))
    goal_slowdown_m: float = param(check=NON_NEGATIVE)

    def __post_init__(self) -> None:
        super().__post_init__()
        need(self.min_tracking_error_m <= self.tracking_error_m,
             "nh_orca.min_tracking_error_m", f"<= tracking_error_m ({self.tracking_error_m})",
             self.min_tracking_error_m)


@dataclass(frozen=True)
class Ga3cConfig(Checked):
    """GA3C-CADRL: see the comments in ``config/baselines.yaml``."""

    model: str = param(note='"" = the shipped ga3c_cadrl.npz')
    max_others: int = param(check=in_range(0, 19), note="the checkpoint's input has 19 slots")
    sensing_horizon_m: float = param(check=POSITIVE, note=".inf: no limit")
    pref_speed_mps: float = param(check=NON_NEGATIVE)
    radius_inflation_m: float = param(check=NON_NEGATIVE)
    turn_time_s: float = param(check=NON_NEGATIVE)
    w_max_radps: float = param(check=NON_NEGATIVE)
    wall_disc_radius_m: float = param(check=POSITIVE)
    wall_disc_spacing_m: float = param(check=POSITIVE)
    wall_range_m: float = param(check=NON_NEGATIVE)
    wall_sectors: int = param(check=in_range(1))
    max_wall_discs: int = param(check=NON_NEGATIVE)


@dataclass(frozen=True)
class BaselinesConfig:
    """Everything in ``config/baselines.yaml``."""

    nh_orca: NhOrcaConfig
    ga3c_cadrl: Ga3cConfig


def load_baseline_config(path: str | Path | None = None) -> BaselinesConfig:
    """Read ``config/baselines.yaml`` (or ``path``); ConfigError names a bad or missing key."""
    return load(BaselinesConfig, Path(path) if path else config_dir() / "baselines.yaml")

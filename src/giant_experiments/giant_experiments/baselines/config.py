"""``config/baselines.yaml``: the tunables of the NH-ORCA and GA3C-CADRL baselines.

The file is the single source of the defaults; the dataclasses only name and check them, so
a typo or an out-of-range value is an error that names the key and the accepted values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from giant_common.config import ConfigError, config_dir, ros_parameters


@dataclass(frozen=True)
class NhOrcaConfig:
    """NH-ORCA: see the comments in ``config/baselines.yaml``."""

    tracking_time_s: float
    tracking_error_m: float
    min_tracking_error_m: float
    safety_margin_m: float
    polygon_samples: int
    time_horizon_s: float
    time_horizon_obst_s: float
    neighbor_dist_m: float
    max_neighbors: int
    wall_half_thickness_m: float
    disc_sides: int
    goal_slowdown_m: float

    def __post_init__(self) -> None:
        _positive(self, "tracking_time_s", "tracking_error_m", "time_horizon_s",
                  "time_horizon_obst_s", "neighbor_dist_m", "wall_half_thickness_m")
        _non_negative(self, "safety_margin_m", "goal_slowdown_m")
        _positive(self, "min_tracking_error_m")
        if self.min_tracking_error_m > self.tracking_error_m:
            raise ConfigError("nh_orca.min_tracking_error_m must be <= tracking_error_m, got "
                              f"{self.min_tracking_error_m} > {self.tracking_error_m}")
        _at_least(self, "polygon_samples", 8)
        _at_least(self, "max_neighbors", 1)
        _at_least(self, "disc_sides", 3)


@dataclass(frozen=True)
class Ga3cConfig:
    """GA3C-CADRL: see the comments in ``config/baselines.yaml``."""

    model: str
    max_others: int
    sensing_horizon_m: float
    pref_speed_mps: float
    radius_inflation_m: float
    turn_time_s: float
    w_max_radps: float
    wall_disc_radius_m: float
    wall_disc_spacing_m: float
    wall_range_m: float
    wall_sectors: int
    max_wall_discs: int

    def __post_init__(self) -> None:
        _positive(self, "sensing_horizon_m", "wall_disc_radius_m", "wall_disc_spacing_m")
        _non_negative(self, "pref_speed_mps", "radius_inflation_m", "turn_time_s", "w_max_radps",
                      "wall_range_m", "max_wall_discs")
        _at_least(self, "wall_sectors", 1)
        if not 0 <= self.max_others <= 19:
            raise ConfigError(f"ga3c_cadrl.max_others must be in [0, 19] (the checkpoint's "
                              f"input has 19 slots), got {self.max_others}")


@dataclass(frozen=True)
class BaselinesConfig:
    nh_orca: NhOrcaConfig
    ga3c_cadrl: Ga3cConfig


def load_baseline_config(path: str | Path | None = None) -> BaselinesConfig:
    """Read ``config/baselines.yaml`` (or ``path``); ConfigError names a bad or missing key."""
    p = Path(path) if path else config_dir() / "baselines.yaml"
    block = ros_parameters(p)
    return BaselinesConfig(_build(NhOrcaConfig, block, "nh_orca", p),
                           _build(Ga3cConfig, block, "ga3c_cadrl", p))


def _build(cls: type, block: dict[str, Any], name: str, path: Path) -> Any:
    section = block.get(name)
    if not isinstance(section, dict):
        raise ConfigError(f"{path}: missing section '{name}'")
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(section) - set(names))
    missing = sorted(set(names) - set(section))
    if unknown or missing:
        raise ConfigError(f"{path}: section '{name}': unknown keys {unknown}, missing keys "
                          f"{missing}; accepted: {names}")
    values = {}
    for f in fields(cls):
        v = section[f.name]
        try:
            values[f.name] = {"int": int, "float": float, "str": str}[str(f.type)](v)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{path}: {name}.{f.name} must be {f.type}, got {v!r}") from e
    try:
        return cls(**values)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from e


def _positive(cfg: Any, *names: str) -> None:
    for n in names:
        v = getattr(cfg, n)
        if not v > 0 or math.isnan(v):
            raise ConfigError(f"{_section(cfg)}.{n} must be > 0, got {v}")


def _non_negative(cfg: Any, *names: str) -> None:
    for n in names:
        v = getattr(cfg, n)
        if not v >= 0:
            raise ConfigError(f"{_section(cfg)}.{n} must be >= 0, got {v}")


def _at_least(cfg: Any, name: str, low: int) -> None:
    if getattr(cfg, name) < low:
        raise ConfigError(f"{_section(cfg)}.{name} must be >= {low}, got {getattr(cfg, name)}")


def _section(cfg: Any) -> str:
    return "nh_orca" if isinstance(cfg, NhOrcaConfig) else "ga3c_cadrl"

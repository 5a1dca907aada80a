"""The bringup configuration: ``config/bringup.yaml`` plus command-line overrides.

One YAML file says what to bring up (scenario, robots, seeds, episodes, clock, grouping,
model, neighbours, output, timeouts, respawn); the runner and the launch file both read it
through :func:`load_config`. The file is the only source of the values (the dataclasses have
no defaults: a key missing from it is an error). Values are checked here, once, with messages
that name the key and the accepted values; nothing in this module touches ROS.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from giant_local_nav.params import VARIANTS

from giant_common.config import ConfigError, config_dir, load_yaml

CLOCKS = ("lockstep", "realtime")
GROUPINGS = ("per_robot", "per_package", "auto")
NEIGHBOURS = ("tracker", "none")


@dataclass(frozen=True)
class Timeouts:
    """Wall-clock limits of the runner (seconds)."""

    ready_s: float
    episode_s: float
    stop_sigint_s: float
    stop_sigterm_s: float
    start_call_s: float


@dataclass(frozen=True)
class Lockstep:
    """Lockstep timing handed to sim_node and local_nav_node (overrides of their YAML)."""

    republish_s: float
    sync_timeout_s: float
    step_timeout_s: float


@dataclass(frozen=True)
class Respawn:
    """Restart a child that dies during an episode (planner, tracker, local_nav)."""

    enabled: bool
    max_restarts: int
    delay_s: float
    keep_running: bool    # a child lost for good: its robots stop, the others finish


@dataclass(frozen=True)
class Render:
    png: bool
    gif: bool
    every_episode: bool


@dataclass(frozen=True)
class Parameters:
    """Extra ROS parameters per node (ROS names -> values), over the nodes' own YAML files."""

    sim: dict
    planner: dict
    tracker: dict
    local_nav: dict


@dataclass(frozen=True)
class BringupConfig:
    """Everything ``giant_bringup`` needs (see config/bringup.yaml for the meaning)."""

    scenario: str
    agents: int
    seed: int
    episodes: int
    clock: str
    real_time_factor: float
    noise: bool
    max_time_s: float
    grouping: str
    auto_per_package_above: int
    variant: str
    model: str
    neighbours: str
    output_dir: str
    output_name: str
    record: str
    diagnostics_period_s: float
    timeouts: Timeouts
    lockstep: Lockstep
    respawn: Respawn
    render: Render
    parameters: Parameters

    def __post_init__(self) -> None:
        def one_of(key: str, value: str, accepted: tuple) -> None:
            if value not in accepted:
                raise ConfigError(f"{key} = {value!r}: accepted values are {list(accepted)}")

        one_of("clock", self.clock, CLOCKS)
        one_of("grouping", self.grouping, GROUPINGS)
        one_of("neighbours", self.neighbours, NEIGHBOURS)
        one_of("variant", self.variant, VARIANTS)
        checks = [("agents", self.agents >= 0, ">= 0 (0: the scenario's own count)"),
                  ("episodes", self.episodes >= 1, ">= 1"),
                  ("real_time_factor", self.real_time_factor > 0, "> 0"),
                  ("max_time_s", self.max_time_s >= 0, ">= 0 (0: robot.yaml's limit)"),
                  ("auto_per_package_above", self.auto_per_package_above >= 0, ">= 0"),
                  ("diagnostics_period_s", self.diagnostics_period_s > 0, "> 0"),
                  ("output_name", bool(self.output_name) and "/" not in self.output_name,
                   "a file name without '/'"),
                  ("respawn.max_restarts", self.respawn.max_restarts >= 0, ">= 0"),
                  ("respawn.delay_s", self.respawn.delay_s >= 0, ">= 0")]
        checks += [(f"timeouts.{f.name}", getattr(self.timeouts, f.name) > 0, "> 0")
                   for f in dataclasses.fields(Timeouts)]
        checks += [(f"lockstep.{f.name}", getattr(self.lockstep, f.name) > 0, "> 0")
                   for f in dataclasses.fields(Lockstep)]
        for key, ok, what in checks:
            if not ok:
                raise ConfigError(f"{key} must be {what}")
        ls = self.lockstep
        if not ls.republish_s < ls.sync_timeout_s < ls.step_timeout_s:
            raise ConfigError(
                "lockstep: need republish_s < sync_timeout_s < step_timeout_s (a lost scan is "
                "re-sent before local_nav gives up on it, and local_nav answers with a stop "
                f"before the simulator steps without it); got {ls.republish_s}, "
                f"{ls.sync_timeout_s}, {ls.step_timeout_s}")
        if self.timeouts.stop_sigint_s + self.timeouts.stop_sigterm_s > 4.5:
            raise ConfigError("timeouts.stop_sigint_s + stop_sigterm_s must be <= 4.5 s: every "
                              "child must be gone within 5 s of a stop")

    def per_package(self, robots: int) -> bool:
        """True: one multi-robot process per package; False: one process per node per robot."""
        if self.grouping == "auto":
            return robots > self.auto_per_package_above
        return self.grouping == "per_package"

    @property
    def output(self) -> Path:
        return Path(self.output_dir)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_SECTIONS = {"Timeouts": Timeouts, "Lockstep": Lockstep, "Respawn": Respawn, "Render": Render,
             "Parameters": Parameters}


def default_path() -> Path:
    return config_dir() / "bringup.yaml"


def _typed(key: str, value: Any, kind: str) -> Any:
    """``value`` as a ``kind`` (a field's annotation); ConfigError naming ``key`` if it isn't."""
    if kind == "bool":
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{key} = {value!r}: must be true or false")
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
            raise ConfigError(f"{key} = {value!r}: must be an integer")
        return int(value)
    if kind == "dict":
        if value is None:
            return {}
        if not isinstance(value, dict):
            raise ConfigError(f"{key} = {value!r}: must be a mapping of ROS parameter names to "
                              "values")
        return dict(value)
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key} = {value!r}: must be a number")
        return float(value)
    if value is None:
        return ""
    if isinstance(value, bool) or not isinstance(value, str | int | float):
        raise ConfigError(f"{key} = {value!r}: must be a string")
    return str(value)


def _build(cls: type, doc: Any, where: str, source: str) -> Any:
    """An instance of ``cls`` from a complete mapping: missing and unknown keys are errors."""
    if not isinstance(doc, dict):
        raise ConfigError(f"{source}: '{where or 'the file'}' must be a mapping")
    fields = {f.name: f.type for f in dataclasses.fields(cls)}
    prefix = f"{where}." if where else ""
    unknown = sorted(set(doc) - set(fields))
    if unknown:
        raise ConfigError(f"{source}: unknown keys {[prefix + k for k in unknown]}; accepted: "
                          f"{[prefix + k for k in fields]}")
    missing = sorted(set(fields) - set(doc))
    if missing:
        raise ConfigError(f"{source}: missing keys {[prefix + k for k in missing]}")
    kwargs = {}
    for name, kind in fields.items():
        if kind in _SECTIONS:
            kwargs[name] = _build(_SECTIONS[kind], doc[name], prefix + name, source)
        else:
            kwargs[name] = _typed(prefix + name, doc[name], kind)
    return cls(**kwargs)


def from_mapping(doc: dict[str, Any], source: str = "bringup config") -> BringupConfig:
    """Build a config from a complete mapping (the YAML file's layout)."""
    return _build(BringupConfig, doc, "", source)


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None
                ) -> BringupConfig:
    """``config/bringup.yaml`` (or ``path``) with ``overrides`` (keys as in the file; a
    section's keys as ``"respawn.enabled"``; None values are ignored) applied on top."""
    p = Path(path) if path else default_path()
    doc = load_yaml(p) or {}
    if not isinstance(doc, dict):
        raise ConfigError(f"{p}: must be a mapping of keys to values")
    merged = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    for key, value in (overrides or {}).items():
        if value is None:
            continue
        if key.startswith("parameters."):   # parameters.<node>.<ROS name>: one value
            _, node, name = (key.split(".", 2) + ["", ""])[:3]
            merged.setdefault("parameters", {})
            merged["parameters"] = dict(merged["parameters"] or {})
            merged["parameters"][node] = {**(merged["parameters"].get(node) or {}), name: value}
        elif "." in key:
            section, sub = key.split(".", 1)
            merged.setdefault(section, {})
            if not isinstance(merged[section], dict):
                raise ConfigError(f"{p}: '{section}' must be a mapping")
            merged[section][sub] = value
        else:
            merged[key] = value
    return from_mapping(merged, str(p))

"""The bringup configuration: ``config/bringup.yaml`` plus command-line overrides.

One YAML file says what to bring up (scenario, robots, seeds, episodes, clock, grouping,
model, neighbours, output, timeouts, respawn); the runner and the launch file both read it
through :func:`load_config`. The file is the only source of the values (the dataclasses have
no defaults: a key missing from it is an error). Values are checked here, once, with messages
that name the key and the accepted values; nothing in this module touches ROS.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from giant_local_nav.variants import GIANT_VARIANTS, NODE_NEIGHBOUR_SOURCES

from giant_common.config import (
    NON_NEGATIVE,
    POSITIVE,
    Check,
    Checked,
    ConfigError,
    choice,
    config_dir,
    from_params,
    in_range,
    load_yaml,
    need,
    param,
)

CLOCKS = ("lockstep", "realtime")
GROUPINGS = ("per_robot", "per_package", "auto")
NEIGHBOURS = NODE_NEIGHBOUR_SOURCES   # local_nav_node's neighbour_source
NODES = ("sim", "planner", "tracker", "local_nav")
FILE_NAME = Check("a file name without '/'", lambda v: bool(v) and "/" not in v)


@dataclass(frozen=True)
class Timeouts(Checked):
    """Wall-clock limits of the runner (seconds)."""

    ready_s: float = param(check=POSITIVE)
    episode_s: float = param(check=POSITIVE)
    stop_sigint_s: float = param(check=POSITIVE)
    stop_sigterm_s: float = param(check=POSITIVE)
    start_call_s: float = param(check=POSITIVE)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.stop_sigint_s + self.stop_sigterm_s > 4.5:
            raise ConfigError("timeouts.stop_sigint_s + stop_sigterm_s must be <= 4.5 s: every "
                              "child must be gone within 5 s of a stop")


@dataclass(frozen=True)
class Lockstep(Checked):
    """Lockstep timing handed to sim_node and local_nav_node (overrides of their YAML)."""

    republish_s: float = param(check=POSITIVE)
    sync_timeout_s: float = param(check=POSITIVE)
    step_timeout_s: float = param(check=POSITIVE)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.republish_s < self.sync_timeout_s < self.step_timeout_s:
            raise ConfigError(
                "lockstep: need republish_s < sync_timeout_s < step_timeout_s (a lost scan is "
                "re-sent before local_nav gives up on it, and local_nav answers with a stop "
                f"before the simulator steps without it); got {self.republish_s}, "
                f"{self.sync_timeout_s}, {self.step_timeout_s}")


@dataclass(frozen=True)
class Respawn(Checked):
    """Restart a child that dies during an episode (planner, tracker, local_nav)."""

    enabled: bool = param()
    max_restarts: int = param(check=NON_NEGATIVE)
    delay_s: float = param(check=NON_NEGATIVE)
    keep_running: bool = param()    # a child lost for good: its robots stop, the others finish


@dataclass(frozen=True)
class Render(Checked):
    png: bool = param()
    gif: bool = param()
    every_episode: bool = param()


@dataclass(frozen=True)
class Parameters:
    """Extra ROS parameters per node (ROS names -> values), over the nodes' own YAML files.

    Read by :func:`node_parameters`, not by the flat loader: the values are mappings whose
    keys are themselves dotted ROS names (``replan.distance``).
    """

    sim: dict = dataclasses.field(default_factory=dict)
    planner: dict = dataclasses.field(default_factory=dict)
    tracker: dict = dataclasses.field(default_factory=dict)
    local_nav: dict = dataclasses.field(default_factory=dict)


@dataclass(frozen=True)
class BringupConfig(Checked):
    """Everything ``giant_bringup`` needs (see config/bringup.yaml for the meaning)."""

    scenario: str = param()
    agents: int = param(check=NON_NEGATIVE, note="0: the scenario's own count")
    seed: int = param(check=NON_NEGATIVE)
    episodes: int = param(check=in_range(1))
    clock: str = param(check=choice(*CLOCKS))
    real_time_factor: float = param(check=POSITIVE)
    noise: bool = param()
    max_time_s: float = param(check=NON_NEGATIVE, note="0: robot.yaml's limit")
    grouping: str = param(check=choice(*GROUPINGS))
    auto_per_package_above: int = param(check=NON_NEGATIVE)
    variant: str = param(check=choice(*GIANT_VARIANTS))
    model: str = param(note='"" = the shipped model')
    neighbours: str = param(check=choice(*NEIGHBOURS))
    output_dir: str = param()
    output_name: str = param(check=FILE_NAME)
    record: str = param(note='"" = no recording')
    diagnostics_period_s: float = param(check=POSITIVE)
    timeouts: Timeouts = param()
    lockstep: Lockstep = param()
    respawn: Respawn = param()
    render: Render = param()
    parameters: Parameters = dataclasses.field(default_factory=Parameters)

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


def default_path() -> Path:
    return config_dir() / "bringup.yaml"


def node_parameters(value: Any, source: str) -> Parameters:
    """The ``parameters`` section: one mapping (or nothing) per node."""
    need(isinstance(value, Mapping), "parameters", f"a mapping with the keys {list(NODES)}",
         value, source)
    unknown, missing = sorted(set(value) - set(NODES)), sorted(set(NODES) - set(value))
    if unknown or missing:
        raise ConfigError(f"{source}: parameters: unknown keys {unknown}, missing keys "
                          f"{missing}; accepted: {list(NODES)}")
    for node in NODES:
        need(value[node] is None or isinstance(value[node], Mapping), f"parameters.{node}",
             "a mapping of ROS parameter names to values", value[node], source)
    return Parameters(**{node: dict(value[node] or {}) for node in NODES})


def from_mapping(doc: Any, source: str = "bringup config") -> BringupConfig:
    """Build a config from a complete mapping (the YAML file's layout): every key must be
    there (the file is the only source of the values), none may be unknown."""
    need(isinstance(doc, Mapping), "bringup config", "a mapping of keys to values", doc, source)
    if "parameters" not in doc:
        raise ConfigError(f"{source}: parameter 'parameters' is missing (must be a mapping "
                          f"with the keys {list(NODES)})")
    rest = {k: v for k, v in doc.items() if k != "parameters"}
    cfg = from_params(BringupConfig, rest, source)
    return dataclasses.replace(cfg, parameters=node_parameters(doc["parameters"], source))


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None
                ) -> BringupConfig:
    """``config/bringup.yaml`` (or ``path``) with ``overrides`` (keys as in the file; a
    section's keys as ``"respawn.enabled"``; None values are ignored) applied on top."""
    p = Path(path) if path else default_path()
    doc = load_yaml(p) or {}
    need(isinstance(doc, Mapping), "bringup config", "a mapping of keys to values", doc, str(p))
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
    from giant_sim.scenarios import fixed_robot_count  # here: keeps the module import light

    if (overrides or {}).get("agents") is None and isinstance(merged.get("scenario"), str) \
            and fixed_robot_count(merged["scenario"]) is not None:
        merged["agents"] = 0    # a map scenario lists its robots: that list is the default
    return from_mapping(merged, str(p))

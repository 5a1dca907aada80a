"""The planner's parameters, read from the workspace's YAML (the one source of every constant).

``config/planner.yaml`` (``planner_node: ros__parameters: {...}``) is both planner_node's ROS
parameter file and the core's defaults, so a value is changed in exactly one place. The robot
radius is not repeated there: it is ``robot.radius`` of ``config/robot.yaml`` (``/**`` block),
read here directly because giant_planner must not depend on giant_sim.

The config directory is found, in order, in ``$GIANT_CONFIG_DIR``, next to the package source
(the package's ``config`` symlink, i.e. an editable install) and in ``share/giant_planner/config``
of the install prefix (colcon install or a wheel's data files).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from giant_common.config import config_dir  # noqa: E402
from giant_planner.errors import ConfigError

PACKAGE = "giant_planner"
NODE_NAME = "planner_node"
PLANNER_FILE = "planner.yaml"
ROBOT_FILE = "robot.yaml"
UNKNOWN_POLICIES = ("obstacle", "free")




def ros_parameters(path: Path, node: str) -> dict[str, Any]:
    """The ``ros__parameters`` mapping of ``node`` in a ROS 2 parameter file."""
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


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> ROS parameter names with dots (``grid.unknown``)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@dataclass(frozen=True)
class PlannerParams:
    """Everything the planning core needs; field docs live as comments in planner.yaml.

    Build it with :func:`load_params` (YAML defaults) or :meth:`from_ros` (a node's parameter
    values); ``dataclasses.replace`` gives variants. Values are checked on construction.
    """

    robot_radius: float
    occupied_threshold: int
    free_threshold: int
    unknown: str
    safety_margin: float
    cost_scaling_distance: float
    cost_weight: float
    snap_tolerance: float
    max_planning_time: float
    path_spacing: float
    shortcut: bool

    #: ROS parameter name of each field (planner.yaml, or robot.yaml for the radius)
    ROS_NAMES = {
        "robot_radius": "robot.radius",
        "occupied_threshold": "grid.occupied_threshold",
        "free_threshold": "grid.free_threshold",
        "unknown": "grid.unknown",
        "safety_margin": "inflation.safety_margin",
        "cost_scaling_distance": "inflation.cost_scaling_distance",
        "cost_weight": "inflation.cost_weight",
        "snap_tolerance": "search.snap_tolerance",
        "max_planning_time": "search.max_planning_time",
        "path_spacing": "path.spacing",
        "shortcut": "path.shortcut",
    }

    def __post_init__(self) -> None:
        def need(ok: bool, field: str, accepted: str) -> None:
            if not ok:
                value = getattr(self, field)
                raise ConfigError(f"{self.ROS_NAMES[field]} = {value!r}: must be {accepted}")

        need(self.robot_radius > 0.0, "robot_radius", "> 0 (m)")
        need(0 <= self.free_threshold <= 100, "free_threshold", "an integer in [0, 100]")
        need(self.free_threshold < self.occupied_threshold <= 100, "occupied_threshold",
             f"an integer in ({self.free_threshold}, 100] (above grid.free_threshold)")
        need(self.unknown in UNKNOWN_POLICIES, "unknown", f"one of {list(UNKNOWN_POLICIES)}")
        need(self.safety_margin >= 0.0, "safety_margin", ">= 0 (m)")
        need(self.cost_scaling_distance >= 0.0, "cost_scaling_distance", ">= 0 (m; 0 = off)")
        need(0.0 <= self.cost_weight <= 15.0, "cost_weight", "in [0, 15] (0 = off)")
        need(self.snap_tolerance >= 0.0, "snap_tolerance", ">= 0 (m)")
        need(self.max_planning_time >= 0.0, "max_planning_time", ">= 0 (s; 0 = no limit)")
        need(self.path_spacing > 0.0, "path_spacing", "> 0 (m)")
        need(isinstance(self.shortcut, bool), "shortcut", "true or false")

    @property
    def inflation_radius(self) -> float:
        """Robot centres closer than this to an obstacle's edge are in collision (m)."""
        return self.robot_radius + self.safety_margin

    @classmethod
    def from_ros(cls, values: dict[str, Any]) -> PlannerParams:
        """Build from ROS parameter names (``grid.unknown`` ...); missing names are an error."""
        kwargs: dict[str, Any] = {}
        for f in fields(cls):
            name = cls.ROS_NAMES[f.name]
            if name not in values:
                raise ConfigError(f"planner parameter '{name}' is missing")
            kwargs[f.name] = _coerce(name, values[name], f.type)
        return cls(**kwargs)


def _coerce(name: str, value: Any, type_name: Any) -> Any:
    """ROS/YAML scalars -> the field's type, with an error naming the parameter."""
    kind = type_name if isinstance(type_name, str) else type_name.__name__
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{name} = {value!r}: must be true or false")
        return value
    if kind in ("int", "float"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{name} = {value!r}: must be a number")
        if kind == "int" and float(value) != int(value):
            raise ConfigError(f"{name} = {value!r}: must be an integer")
        return int(value) if kind == "int" else float(value)
    if not isinstance(value, str):
        raise ConfigError(f"{name} = {value!r}: must be a string")
    return value


def robot_radius(directory: Path | None = None) -> float:
    """``robot.radius`` from robot.yaml's ``/**`` block (shared by every package)."""
    path = (directory or config_dir()) / ROBOT_FILE
    block = ros_parameters(path, "/**")
    try:
        return float(block["robot"]["radius"])
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(f"{path}: missing or non-numeric 'robot.radius'") from e


def node_defaults(directory: Path | None = None) -> dict[str, Any]:
    """All planner_node parameters with their YAML defaults, as ROS names.

    planner.yaml's block plus ``robot.radius`` from robot.yaml; the node declares exactly these.
    """
    d = directory or config_dir()
    values = flatten(ros_parameters(d / PLANNER_FILE, NODE_NAME))
    values["robot.radius"] = robot_radius(d)
    return values


def load_params(directory: Path | None = None) -> PlannerParams:
    """The core's parameters as configured in the YAML files."""
    return PlannerParams.from_ros(node_defaults(directory))


@dataclass(frozen=True)
class NodeSettings:
    """planner_node's own parameters (deployment and replanning), checked like the core's."""

    frame_id: str
    map_topic: str
    num_robots: int
    replan_distance: float
    replan_min_interval: float
    warn_throttle_s: float
    max_map_cells: int

    ROS_NAMES = {
        "frame_id": "frame_id",
        "map_topic": "map_topic",
        "num_robots": "num_robots",
        "replan_distance": "replan.distance",
        "replan_min_interval": "replan.min_interval",
        "warn_throttle_s": "warn_throttle_s",
        "max_map_cells": "grid.max_cells",
    }

    def __post_init__(self) -> None:
        if not self.frame_id:
            raise ConfigError("frame_id = '': must name the global frame, e.g. 'map'")
        if not self.map_topic:
            raise ConfigError("map_topic = '': must name the map topic, e.g. '/map'")
        if self.num_robots < 0:
            raise ConfigError(f"num_robots = {self.num_robots}: must be >= 0")
        if self.replan_distance < 0:
            raise ConfigError(f"replan.distance = {self.replan_distance}: must be >= 0 (m; "
                              "0 = never replan on deviation)")
        if self.replan_min_interval < 0:
            raise ConfigError(f"replan.min_interval = {self.replan_min_interval}: must be >= 0 s")
        if not self.warn_throttle_s >= 0:
            raise ConfigError(f"warn_throttle_s = {self.warn_throttle_s}: must be >= 0 s")
        if self.max_map_cells < 0:
            raise ConfigError(f"grid.max_cells = {self.max_map_cells}: must be >= 0 (0 = no "
                              "limit)")

    @classmethod
    def from_ros(cls, values: dict[str, Any]) -> NodeSettings:
        """Build from ROS parameter names; missing names are an error."""
        kwargs: dict[str, Any] = {}
        for f in fields(cls):
            name = cls.ROS_NAMES[f.name]
            if name not in values:
                raise ConfigError(f"planner_node parameter '{name}' is missing")
            kwargs[f.name] = _coerce(name, values[name], f.type)
        return cls(**kwargs)

"""The planner's parameters, read from the workspace's YAML (the one source of every constant).

``config/planner.yaml`` (``planner_node: ros__parameters: {...}``) is both planner_node's ROS
parameter file and the core's defaults, so a value is changed in exactly one place. The robot
radius is not repeated there: it is ``robot.radius`` of ``config/robot.yaml``, read through
``giant_common.robot`` like every other robot constant. Which robots a node serves
(``num_robots``, ``robot_namespaces``) is not a planning parameter: ``giant_common.ros``
declares it for every node.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from giant_common.robot import shared_params

from giant_common.config import (
    FINITE_NON_NEGATIVE,
    NON_NEGATIVE,
    POSITIVE,
    Checked,
    ConfigError,
    choice,
    config_dir,
    flatten,
    from_params,
    in_range,
    need,
    non_empty,
    param,
    param_names,
    ros_parameters,
)

__all__ = ["ConfigError", "NodeSettings", "PlannerParams", "config_dir", "load_params",
           "node_defaults", "robot_radius", "ros_parameters"]

PACKAGE = "giant_planner"
NODE_NAME = "planner_node"
PLANNER_FILE = "planner.yaml"
ROBOT_FILE = "robot.yaml"
UNKNOWN_POLICIES = ("obstacle", "free")


@dataclass(frozen=True)
class PlannerParams(Checked):
    """Everything the planning core needs; field docs live as comments in planner.yaml.

    Build it with :func:`load_params` (YAML defaults) or :meth:`from_ros` (a node's parameter
    values); ``dataclasses.replace`` gives variants. Values are checked on construction.
    """

    robot_radius: float = param(ros="robot.radius", check=POSITIVE, note="m")
    occupied_threshold: int = param(ros="grid.occupied_threshold", check=in_range(0, 100))
    free_threshold: int = param(ros="grid.free_threshold", check=in_range(0, 100))
    unknown: str = param(ros="grid.unknown", check=choice(*UNKNOWN_POLICIES))
    safety_margin: float = param(ros="inflation.safety_margin", check=NON_NEGATIVE, note="m")
    cost_scaling_distance: float = param(ros="inflation.cost_scaling_distance",
                                         check=NON_NEGATIVE, note="m; 0 = off")
    cost_weight: float = param(ros="inflation.cost_weight", check=in_range(0.0, 15.0),
                               note="0 = off")
    snap_tolerance: float = param(ros="search.snap_tolerance", check=NON_NEGATIVE, note="m")
    max_planning_time: float = param(ros="search.max_planning_time", check=NON_NEGATIVE,
                                     note="s; 0 = no limit")
    path_spacing: float = param(ros="path.spacing", check=POSITIVE, note="m")
    shortcut: bool = param(ros="path.shortcut")

    def __post_init__(self) -> None:
        super().__post_init__()
        need(self.free_threshold < self.occupied_threshold, "grid.occupied_threshold",
             f"an integer in ({self.free_threshold}, 100] (above grid.free_threshold)",
             self.occupied_threshold)

    @property
    def inflation_radius(self) -> float:
        """Robot centres closer than this to an obstacle's edge are in collision (m)."""
        return self.robot_radius + self.safety_margin

    @classmethod
    def from_ros(cls, values: dict[str, Any], source: str = NODE_NAME) -> PlannerParams:
        """Build from ROS parameter names (``grid.unknown`` ...); missing names are an error,
        names of other readers (the node's own settings) are left to them."""
        return from_params(cls, values, source, unknown="ignore")


def robot_radius(directory: Path | None = None) -> float:
    """``robot.radius`` of robot.yaml (shared by every package)."""
    return shared_params(str((directory or config_dir()) / ROBOT_FILE)).robot.radius


def node_defaults(directory: Path | None = None) -> dict[str, Any]:
    """All planner_node parameters with their YAML defaults, as ROS names.

    planner.yaml's block plus ``robot.radius`` from robot.yaml; the node declares exactly these
    (and the robot selection of ``giant_common.ros``).
    """
    d = directory or config_dir()
    values = flatten(ros_parameters(d / PLANNER_FILE, NODE_NAME))
    values["robot.radius"] = robot_radius(d)
    known = set(param_names(PlannerParams)) | set(param_names(NodeSettings))
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"{d / PLANNER_FILE}: unknown parameter(s) {unknown}; accepted: "
                          f"{sorted(known)}")
    return values


def load_params(directory: Path | None = None) -> PlannerParams:
    """The core's parameters as configured in the YAML files."""
    d = directory or config_dir()
    return PlannerParams.from_ros(node_defaults(d), str(d / PLANNER_FILE))


@dataclass(frozen=True)
class NodeSettings(Checked):
    """planner_node's own parameters (deployment and replanning), checked like the core's."""

    frame_id: str = param(check=non_empty("map"), note="the global frame")
    map_topic: str = param(check=non_empty("/map"))
    replan_distance: float = param(ros="replan.distance", check=NON_NEGATIVE,
                                   note="m; 0 = never replan on deviation")
    replan_min_interval: float = param(ros="replan.min_interval", check=NON_NEGATIVE,
                                       note="s")
    warn_throttle_s: float = param(check=FINITE_NON_NEGATIVE, note="s")
    max_map_cells: int = param(ros="grid.max_cells", check=NON_NEGATIVE, note="0 = no limit")

    @classmethod
    def from_ros(cls, values: dict[str, Any], source: str = NODE_NAME) -> NodeSettings:
        """Build from ROS parameter names; missing names are an error."""
        return from_params(cls, values, source, unknown="ignore")

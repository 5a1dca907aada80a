"""Which processes a bringup starts, with which parameters (no ROS imports).

The runner and ``launch/giant.launch.py`` both turn a :class:`BringupConfig` into the same
list of :class:`ChildSpec`: one ``sim_node``, and per package (planner, tracker, local_nav)
either one multi-robot process (``num_robots``) or one process per robot in the robot's
namespace (``-r __ns:=/robot_<i>``, relative topics).

Parameters of a child are the node's own YAML block (sim.yaml, planner.yaml, ...) on top of
robot.yaml's shared constants, with the bringup's overrides last, as ROS names (``robot.radius``;
sim.yaml's ``noise`` switch and robot.yaml's ``noise.*`` section are different parameters).
They are handed over as one parameter file per child with the ``/**`` key: a block keyed by
the node's name would not apply to a node in a namespace (rcl matches the fully qualified
name), and a single-node process may safely take everything under ``/**``. Strings are
quoted: rcl would read a bare ``inf`` as a number.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import yaml

from giant_bringup.stack.config import BringupConfig
from giant_common.config import config_dir, flatten, ros_parameters

SIM, PLANNER, TRACKER, LOCAL_NAV = "sim", "planner", "tracker", "local_nav"
ROLES = (SIM, PLANNER, TRACKER, LOCAL_NAV)


@dataclass(frozen=True)
class NodeKind:
    """A node executable of the workspace and where its parameters live."""

    role: str
    package: str
    executable: str
    params_file: str      # file in config/ holding ``<node>: ros__parameters``
    node_name: str


KINDS = {
    SIM: NodeKind(SIM, "giant_sim", "sim_node", "sim.yaml", "sim_node"),
    PLANNER: NodeKind(PLANNER, "giant_planner", "planner_node", "planner.yaml", "planner_node"),
    TRACKER: NodeKind(TRACKER, "giant_tracker", "tracker_node", "tracker.yaml", "tracker_node"),
    LOCAL_NAV: NodeKind(LOCAL_NAV, "giant_local_nav", "local_nav_node", "local_nav.yaml",
                        "local_nav_node"),
}


@dataclass(frozen=True)
class ChildSpec:
    """One process of the bringup."""

    name: str                         # unique, for logs and reports: tracker_node[robot_2]
    kind: NodeKind
    namespace: str                    # "" (serves ``robots`` by name) or "robot_<i>"
    robots: tuple[str, ...]           # namespaces of the robots it serves ('' = none: sim)
    parameters: dict[str, Any] = field(default_factory=dict)   # ROS names -> values

    @property
    def respawnable(self) -> bool:
        """A dead sim_node takes the world with it: only the other nodes can come back."""
        return self.kind.role != SIM

    def ros_args(self, params_file: str) -> list[str]:
        """Command-line arguments after the executable."""
        args = ["--ros-args"]
        if self.namespace:
            args += ["-r", f"__ns:=/{self.namespace}"]
        return args + ["--params-file", params_file]


def node_parameters(kind: NodeKind, overrides: dict[str, Any]) -> dict[str, Any]:
    """robot.yaml's constants, the node's YAML block, then ``overrides`` (ROS names)."""
    cdir = config_dir()
    out = flatten(ros_parameters(cdir / "robot.yaml"))
    out.update(flatten(ros_parameters(cdir / kind.params_file, kind.node_name)))
    out.update(flatten(overrides))
    return out


def robot_names(n: int) -> list[str]:
    return [f"robot_{i}" for i in range(n)]


def child_specs(cfg: BringupConfig, n_robots: int, seed: int, paused: bool = True
                ) -> list[ChildSpec]:
    """The processes of one episode of ``cfg`` with ``n_robots`` robots and ``seed``.

    ``paused``: the simulator waits at step 0 for ``~/start`` (the runner calls it once every
    node is ready); the launch file, which has nobody to call it, starts it unpaused."""
    lockstep = cfg.clock == "lockstep"
    sim = node_parameters(KINDS[SIM], {
        "scenario": cfg.scenario, "agents": int(n_robots), "seed": int(seed),
        "noise": cfg.noise, "clock_mode": cfg.clock, "real_time_factor": cfg.real_time_factor,
        "start_paused": bool(paused), "hold_when_done": True, "max_time_s": float(cfg.max_time_s),
        "publish_ground_truth": True, "exit_when_done": False,
        "lockstep_republish_s": cfg.lockstep.republish_s,
        "lockstep_timeout_s": cfg.lockstep.step_timeout_s, "use_sim_time": False,
        **cfg.parameters.sim})
    specs = [ChildSpec("sim_node", KINDS[SIM], "", (), sim)]
    nav_overrides = {"variant": cfg.variant, "model": cfg.model,
                     "neighbour_source": cfg.neighbours,   # one vocabulary (variants.py)
                     "sync_inputs": lockstep, "sync_timeout_s": cfg.lockstep.sync_timeout_s,
                     "diagnostics_period_s": cfg.diagnostics_period_s}
    roles = [PLANNER] + ([TRACKER] if cfg.neighbours == "tracker" else []) + [LOCAL_NAV]
    names = robot_names(n_robots)
    for role in roles:
        kind = KINDS[role]
        extra = {"use_sim_time": True, **(nav_overrides if role == LOCAL_NAV else {}),
                 **getattr(cfg.parameters, role)}
        # The deadlock recovery's draws come from the episode seed and each robot's name, so
        # an episode reruns alike, in one process for all robots or one per robot, and as in
        # the in-process evaluation.
        if role == LOCAL_NAV and "recovery.seed" not in flatten(extra):
            extra["recovery.seed"] = int(seed)
        if cfg.per_package(n_robots):
            params = node_parameters(kind, {**extra, "num_robots": int(n_robots)})
            specs.append(ChildSpec(kind.executable, kind, "", tuple(names), params))
        else:
            params = node_parameters(kind, {**extra, "num_robots": 0})
            specs += [ChildSpec(f"{kind.executable}[{ns}]", kind, ns, (ns,), params)
                      for ns in names]
    return specs


class _QuotedDumper(yaml.SafeDumper):
    """Every string double-quoted, so that rcl types it as a string."""


_QuotedDumper.add_representer(
    str, lambda d, v: d.represent_scalar("tag:yaml.org,2002:str", v, style='"'))


def params_document(spec: ChildSpec) -> str:
    """The parameter file of ``spec`` (YAML text): everything under ``/**``."""
    return yaml.dump({"/**": {"ros__parameters": spec.parameters}}, Dumper=_QuotedDumper,
                     sort_keys=False)

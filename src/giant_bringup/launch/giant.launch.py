"""ROS 2 launch file: the GIANT stack as giant_bringup starts it, for ``ros2 launch``.

    ros2 launch launch/giant.launch.py                        # config/bringup.yaml
    ros2 launch launch/giant.launch.py agents:=3 scenario:=doorway_eval clock:=realtime
    ros2 launch giant_bringup giant.launch.py agents:=3       # from an installed workspace
    ros2 launch launch/giant.launch.py param:="sim.exit_when_done=true sim.real_time_factor=2.0"

A thin mirror of the runner: the launch arguments are giant_bringup's options (``config``,
``scenario``, ``agents``, ``seed``, ``clock``, ``grouping``, ``neighbours``, ``model``,
``max_time`` for ``--max-time``, ``param`` for the ``--param NODE.NAME=VALUE`` items,
space-separated) plus ``variant``; they go through ``giant_bringup.stack.config`` and
``giant_bringup.stack.layout.child_specs``, so the processes, namespaces, grouping and
parameters are the runner's. Each node gets the runner's parameter file
(``layout.params_document``: strings quoted; kept in ``params/`` of the launch's log
directory), not a dict: launch_ros writes a dict as unquoted YAML, and rcl then types a
string such as ``no_return: inf`` as a double.

Every node is required: when one exits, for whatever reason, the launch stops the others
and ends (as the runner ends an episode whose child died). What only the runner does --
waiting for readiness before the first step, scoring, pictures, several episodes, respawn,
recording -- is not here: the simulator starts unpaused, logs each robot's arrival and holds
once the episode is over (``param:=sim.exit_when_done=true`` ends the launch instead).
"""

from __future__ import annotations

import shlex
from pathlib import Path

import launch.logging
import yaml
from launch.actions import (
    DeclareLaunchArgument,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
    Shutdown,
)
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

# launch argument -> bringup config key (giant_bringup's option of the same name)
ARGUMENTS = {"scenario": "scenario", "agents": "agents", "seed": "seed", "clock": "clock",
             "grouping": "grouping", "neighbours": "neighbours", "model": "model",
             "max_time": "max_time_s", "variant": "variant"}
HELP = {"config": "bringup YAML (default config/bringup.yaml)",
        "max_time": "episode time limit in sim seconds (giant_bringup --max-time)",
        "variant": "policy variant (bringup.yaml's 'variant')",
        "param": "extra ROS parameters, space-separated NODE.NAME=VALUE items "
                 "(giant_bringup --param), e.g. 'sim.real_time_factor=2.0'"}


def _config(context):
    """The bringup config of this launch's arguments (values read as YAML, as --param's)."""
    from giant_bringup.stack.cli import param_overrides
    from giant_bringup.stack.config import load_config

    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context).strip()

    overrides = {key: yaml.safe_load(arg(name)) for name, key in ARGUMENTS.items() if arg(name)}
    overrides.update(param_overrides(shlex.split(arg("param"))))
    return load_config(arg("config") or None, overrides)


def _required(node: Node, name: str) -> RegisterEventHandler:
    """When ``node`` exits, the launch ends (the runner's rule: no episode without it)."""
    def on_exit(event, context):
        # Once the launch is shutting down every node exits: nothing more to do.
        return None if context.is_shutdown else [Shutdown(reason=f"required node {name} exited")]
    return RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit))


def _nodes(context):
    from giant_bringup.stack.layout import child_specs, params_document
    from giant_local_nav.models import ModelError, resolve_model
    from giant_sim.scenarios import ScenarioError, load_scenario

    from giant_common.config import ConfigError, config_dir

    try:
        cfg = _config(context)
        n = load_scenario(cfg.scenario, agents=cfg.agents or None, seed=cfg.seed).n
        if cfg.model:
            resolve_model(cfg.model, cfg.variant)
        specs = child_specs(cfg, n, cfg.seed, paused=False)
        config = str(config_dir())
    except (ConfigError, ScenarioError, ModelError, yaml.YAMLError) as e:
        raise RuntimeError(f"giant.launch.py: {e}") from e
    # beside this launch's logs ("All log files can be found below ..."), as the runner keeps
    # them beside its own: what each node was given stays there to read
    params_dir = Path(launch.logging.launch_config.log_dir) / "params"
    params_dir.mkdir(parents=True, exist_ok=True)
    actions = []
    for s in specs:
        params = params_dir / f"{s.kind.node_name}{'_' + s.namespace if s.namespace else ''}.yaml"
        params.write_text(params_document(s))
        node = Node(package=s.kind.package, executable=s.kind.executable, name=s.kind.node_name,
                    namespace=s.namespace or "", parameters=[str(params)], output="screen",
                    additional_env={"GIANT_CONFIG_DIR": config, "PYTHONUNBUFFERED": "1"})
        actions += [node, _required(node, s.name)]
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        # One host: keep DDS on loopback (widen it for a real fleet, see README).
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        DeclareLaunchArgument("config", default_value="", description=HELP["config"]),
        *[DeclareLaunchArgument(name, default_value="",
                                description=HELP.get(name, f"giant_bringup --{name}"))
          for name in (*ARGUMENTS, "param")],
        OpaqueFunction(function=_nodes),
    ])

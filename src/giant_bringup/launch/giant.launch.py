"""ROS 2 launch file: the GIANT stack as giant_bringup starts it, for a full ROS 2 install.

    ros2 launch launch/giant.launch.py                        # config/bringup.yaml
    ros2 launch launch/giant.launch.py scenario:=doorway_eval agents:=5 clock:=realtime

A thin mirror of the runner: it reads the same config/bringup.yaml (or ``config:=FILE``)
through ``giant_bringup.stack.config`` and starts the same processes with the same
parameters (``giant_bringup.stack.layout.child_specs``). What only the runner does --
waiting for readiness before the first step, scoring, pictures, stopping at the end, respawn
-- is not here: the simulator starts unpaused and holds once the episode is over. It needs
``launch`` and ``launch_ros``, which the PyPI wheels of this project do not have; use
``giant_bringup`` there.
"""

from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

OVERRIDES = {"scenario": str, "agents": int, "seed": int, "clock": str, "grouping": str,
             "model": str, "neighbours": str, "variant": str}


def _nodes(context):
    from giant_bringup.stack.config import load_config
    from giant_bringup.stack.layout import child_specs
    from giant_sim.scenarios import load_scenario

    given = {k: LaunchConfiguration(k).perform(context) for k in OVERRIDES}
    overrides = {k: OVERRIDES[k](v) for k, v in given.items() if v != ""}
    cfg = load_config(LaunchConfiguration("config").perform(context) or None, overrides)
    n = load_scenario(cfg.scenario, agents=cfg.agents or None, seed=cfg.seed).n
    return [Node(package=s.kind.package, executable=s.kind.executable, name=s.kind.node_name,
                 namespace=s.namespace or "", parameters=[s.parameters], output="screen")
            for s in child_specs(cfg, n, cfg.seed, paused=False)]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        # One host: keep DDS on loopback (widen it for a real fleet, see README).
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        DeclareLaunchArgument("config", default_value="",
                              description="bringup YAML (default config/bringup.yaml)"),
        *[DeclareLaunchArgument(k, default_value="", description=f"override of '{k}'")
          for k in OVERRIDES],
        OpaqueFunction(function=_nodes),
    ])

"""What every GIANT node does the same way: headings, QoS, which robots it serves, ``main``.

Kept in one place so the nodes cannot drift apart: one robot selection with one set of checks
(``robot_namespaces`` / ``num_robots`` / the node's own namespace), one exit-code contract
(0 normal end and Ctrl-C, 2 bad parameter or configuration, with a one-line message that names
the parameter and the accepted values and no traceback) and one spin loop
(:mod:`giant_common.executor`), in which a command line's ``-p name:=value`` wins over every
params file (:func:`node_arguments`). rclpy is imported lazily, so the pure helpers (headings,
namespace checks, the command-line scan) work, and are tested, without a ROS installation.
"""

from __future__ import annotations

import contextlib
import math
import re
import signal
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from giant_common.config import ConfigError, message

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
ROBOT_PARAMETERS = ("robot_namespaces", "num_robots")


# ------------------------------------------------------------------------- headings
def yaw_of(q: Any) -> float:
    """Heading (rotation about z) of a geometry_msgs/Quaternion."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def set_yaw(q: Any, yaw: float) -> Any:
    """Write the rotation by ``yaw`` about z into the quaternion ``q``; returns ``q``."""
    q.x = q.y = 0.0
    q.z = math.sin(0.5 * yaw)
    q.w = math.cos(0.5 * yaw)
    return q


# ------------------------------------------------------------------------- QoS
def latched_qos() -> Any:
    """Reliable, transient local, depth 1: the last map, goal or plan reaches late joiners."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL,
                      history=HistoryPolicy.KEEP_LAST)


def sensor_qos() -> Any:
    """rclpy's sensor-data profile (best effort, small queue), as LiDAR drivers publish."""
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


# ------------------------------------------------------------------------- robots
def served_namespaces(names: Any, num_robots: Any, own_namespace: str = "/") -> list[str]:
    """The robot namespaces a node serves (``""`` = the node's own namespace, relative topics).

    ``names`` (``robot_namespaces``) wins over ``num_robots`` (``robot_0`` ..
    ``robot_{n-1}``); with neither, a node started in a namespace (``-r __ns:=/robot_0``)
    serves that one robot. A node with no robot at all would idle silently on ``/scan``,
    ``/odom``..., so that is a ConfigError saying how to name the robots.
    """
    if names is None or (not isinstance(names, str) and len(names) == 0):
        names = []
    if isinstance(names, str) or not all(isinstance(n, str) for n in names):
        raise ConfigError(message("robot_namespaces", 'a string array, e.g. "[robot_0, robot_1]"',
                                  names))
    if isinstance(num_robots, bool) or not isinstance(num_robots, int) or num_robots < 0:
        raise ConfigError(message("num_robots", "an integer >= 0", num_robots))
    out = [n.strip("/") for n in names]
    if not out and num_robots:
        out = [f"robot_{i}" for i in range(num_robots)]
    for n in out:
        if not NAME_RE.match(n):
            raise ConfigError(message("robot_namespaces", "a list of ROS names such as 'robot_0' "
                                      "(letters, digits, '_', '/'-separated)", list(names)))
    if len(set(out)) != len(out):
        raise ConfigError(message("robot_namespaces", "a list of unique names", out))
    if not out and own_namespace.strip("/") == "":
        raise ConfigError("no robot to serve: set robot_namespaces (e.g. -p "
                          "\"robot_namespaces:=[robot_0, robot_1]\"), num_robots (an integer "
                          ">= 1) or start the node in a robot's namespace (-r __ns:=/robot_0)")
    return out or [""]


def declare_robots(node: Any) -> list[str]:
    """Declare ``robot_namespaces`` and ``num_robots`` on ``node`` (in code, not in a node's
    YAML block: which robots is the caller's choice, not a node default) and return
    :func:`served_namespaces`."""
    values = declare_parameters(node, {"robot_namespaces": [], "num_robots": 0})
    return served_namespaces(values["robot_namespaces"], values["num_robots"],
                             node.get_namespace())


def declare_parameters(node: Any, defaults: Mapping[str, Any]) -> dict[str, Any]:
    """Declare each parameter with its default and return the values the node was given.

    Dynamically typed, so a value of another type reaches the configuration loader, whose
    message names the parameter and the accepted values (``-p real_time_factor:=2``, an int,
    is accepted as a number), instead of rclpy's type exception.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    dynamic = ParameterDescriptor(dynamic_typing=True)
    out: dict[str, Any] = {}
    for name, value in defaults.items():
        v = list(value) if isinstance(value, tuple) else value
        out[name] = node.declare_parameter(name, v, dynamic).value
    return out


def topic(ns: str, name: str) -> str:
    """``/<ns>/<name>`` for a served namespace, ``name`` (relative) for the node's own."""
    return f"/{ns}/{name}" if ns else name


# ------------------------------------------------------------------------- command line
_PARAM_FLAGS = frozenset({"-p", "--param"})
# rcl's other flags that take the next argument as their value (rcl/arguments.h).
_VALUE_FLAGS = frozenset({"-r", "--remap", "--params-file", "-e", "--enclave", "--log-level",
                          "--log-config-file", "--log-file-name"})


def command_line_parameters(argv: Sequence[str]) -> list[str]:
    """The ``name:=value`` rules of the ``-p`` / ``--param`` flags of ``argv``, in order.

    Scans as ``rcl_parse_arguments`` does: ROS arguments run from each ``--ros-args`` to the
    next ``--`` or the end (a program's own arguments lie outside), and a flag that takes a
    value consumes the next argument, so a remap rule or a file name is never read as a flag.
    Meant for a command line rclpy.init has accepted: every argument of a section is then one
    rcl knows, and every rule is well formed.
    """
    rules: list[str] = []
    ros = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if not ros:
            ros = a == "--ros-args"
        elif a == "--":
            ros = False
        elif a in _PARAM_FLAGS or a in _VALUE_FLAGS:
            if a in _PARAM_FLAGS and i + 1 < len(argv):
                rules.append(argv[i + 1])
            i += 1
        i += 1
    return rules


def node_arguments(argv: Sequence[str]) -> list[str] | None:
    """``cli_args`` for a node of this process: its command line's ``-p`` rules once more.

    rcl puts a command line's ``-p`` in the ``/**`` wildcard block, which a node's own block of
    any ``--params-file`` (``sim_node:``, ``planner_node:``...) overrides, whatever the order
    on the command line: ``--params-file config/sim.yaml -p agents:=3`` would keep sim.yaml's
    ``agents``. A node's own arguments take precedence over the process's, so given again
    there the rules win over every params file, still typed by rcl's own YAML value parser.
    Params files alone (the launch file, giant_bringup) keep the standard precedence. None
    when there is no ``-p``.
    """
    rules = command_line_parameters(argv)
    return ["--ros-args", *(x for r in rules for x in ("-p", r))] if rules else None


# ------------------------------------------------------------------------- main
def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def run(factory: Callable[..., Any], name: str, args: Sequence[str] | None = None, *,
        errors: tuple[type[BaseException], ...] = (),
        on_exit: Callable[[Any], None] | None = None) -> int:
    """The ``main`` of every node: build it with ``factory`` and spin until shutdown.

    ``factory(cli_args=...)`` (the node class, passing ``cli_args`` on to rclpy's Node) gets
    :func:`node_arguments` of the command line (``args``, else ``sys.argv``), so a ``-p``
    there wins over the params files.

    Returns the exit status: 0 on a normal end (Ctrl-C, SIGTERM, or ``SystemExit(0)`` from
    a callback, e.g. sim_node's ``exit_when_done``), 2 when building the node raised a
    ConfigError, an rclpy parameter exception or one of ``errors`` (a wrong model file);
    that message is printed as one line on stderr, without a traceback. ``on_exit(node)``
    runs before the node is destroyed (local_nav_node stops every robot there).
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    from giant_common.executor import spin

    argv = list(args) if args is not None else list(sys.argv)
    rclpy.init(args=argv)
    try:
        node = factory(cli_args=node_arguments(argv))
    except (ConfigError, ParameterException) as e:
        print(f"{name}: bad parameter: {_one_line(e)}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except errors as e:
        print(f"{name}: error: {_one_line(e)}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        rclpy.try_shutdown()
        return 0
    code = 0
    try:
        spin(node)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if node.context.ok():
            raise           # a real error; otherwise a message taken while shutting down
    finally:
        # Ctrl-C under ros2 launch arrives twice (the terminal's SIGINT and launch's own): the
        # second must cut short neither the orderly stop nor the interpreter's exit after it,
        # so SIGINT stays ignored from here on (SIGTERM still ends a stop that hangs, and
        # launch escalates to it).
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        if on_exit is not None:
            with contextlib.suppress(Exception):   # the context may already be shut down
                on_exit(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return code

"""Every node's start-up contract for bad parameters: exit status 2 and one stderr line naming
the parameter and the accepted values (no traceback), and no node idling without a robot.

The real executables are run (as ``ros2 run`` would), with ROS's argument syntax; a command
line's ``-p`` wins over every params file, whatever their order (``giant_common.ros.run``).
"""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
import yaml
from giant_common.ros import node_arguments
from rosutil import CONFIG, executable, node_process, spin_until

from giant_common.config import flatten, ros_parameters

# (executable, a value of the wrong type, an out-of-range value) with the words each message
# must contain: the parameter and its accepted values.
CASES = {
    "sim_node": (("noise:=maybe", "'noise'", "true or false"),
                 ("substeps:=0", "'substeps'", ">= 1")),
    "planner_node": (("path.shortcut:=sometimes", "'path.shortcut'", "true or false"),
                     ("grid.unknown:=maybe", "'grid.unknown'", "['obstacle', 'free']")),
    "tracker_node": (("ego.filter:=perhaps", "'ego.filter'", "true or false"),
                     ("kalman.accel_sigma:=-1.0", "'kalman.accel_sigma'", "> 0")),
    "local_nav_node": (("sync_inputs:=later", "'sync_inputs'", "true or false"),
                       ("max_nan_fraction:=1.5", "'max_nan_fraction'", "in [0, 1]")),
}
MULTI_ROBOT = ("planner_node", "tracker_node", "local_nav_node")


def _run(name: str, *ros_args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([executable(name), "--ros-args", *ros_args], capture_output=True,
                          text=True, timeout=timeout, env=env)


def _assert_usage_error(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    assert all(w in r.stderr for w in words), (words, r.stderr)


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("which", [0, 1], ids=["wrong_type", "out_of_range"])
def test_bad_value_exits_2_naming_parameter_and_accepted_values(name, which):
    arg, *words = CASES[name][which]
    robots = ["-p", "num_robots:=1"] if name in MULTI_ROBOT else []
    _assert_usage_error(_run(name, *robots, "-p", arg), *words)


@pytest.mark.parametrize("name", MULTI_ROBOT)
def test_negative_robot_count_exits_2(name):
    _assert_usage_error(_run(name, "-p", "num_robots:=-3"), "'num_robots'", ">= 0", "-3")


@pytest.mark.parametrize("name", MULTI_ROBOT)
def test_no_robot_to_serve_says_so(name):
    """No namespace, num_robots 0 and no robot_namespaces: the node would idle on /scan."""
    _assert_usage_error(_run(name), "no robot to serve", "robot_namespaces", "num_robots",
                        "__ns")


def test_bad_robot_namespace_exits_2():
    _assert_usage_error(_run("planner_node", "-p", "robot_namespaces:=['robot 0']"),
                        "'robot_namespaces'", "ROS names")


def test_readme_order_serves_the_requested_robots():
    """README: robot.yaml, then the node's file, then -p num_robots: the robots asked for."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    for name, own in (("planner_node", "planner.yaml"), ("local_nav_node", "local_nav.yaml")):
        proc = subprocess.Popen(
            [executable(name), "--ros-args", "--params-file", str(CONFIG / "robot.yaml"),
             "--params-file", str(CONFIG / own), "-p", "num_robots:=3"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        try:
            line = ""
            for line in proc.stdout:       # the start-up line names the robots served
                if "robot_2" in line or proc.poll() is not None:
                    break
        finally:
            proc.send_signal(signal.SIGINT)
            rc = proc.wait(timeout=20)
        assert "robot_0" in line and "robot_2" in line, line
        assert rc == 0, rc          # Ctrl-C is a normal end


# node -> (a key of its own YAML block, the -p value, the value rcl types it as; a key the
# test's own params file sets in the node's block, to a value that is not the node's default)
OVERRIDES = {
    "sim_node": ("agents", "3", 3, "seed", 7),
    "planner_node": ("warn_throttle_s", "1.5", 1.5, "grid.free_threshold", 20),
    "tracker_node": ("node.warn_throttle_s", "0.5", 0.5, "node.use_map", False),
    "local_nav_node": ("stale_timeout_s", "0.25", 0.25, "batch_window_s", 0.02),
}


@pytest.fixture(scope="module")
def client_node():
    """An rclpy node of the test process, in its own context."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f"test_node_params_{os.getpid()}", context=ctx)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _get_parameters(node, proc, target: str, names: list[str], timeout: float = 60.0) -> dict:
    """``names`` of the node ``target`` (fully qualified), read by its get_parameters service."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    client = node.create_client(GetParameters, f"{target}/get_parameters")
    try:
        assert spin_until(node, client.service_is_ready, timeout, proc), \
            f"{target}/get_parameters not served (exit status {proc.poll()})"
        # A request sent the moment the service is discovered can lose its response while the
        # server has not matched the client's response reader yet (DDS discovery is per
        # endpoint): ask again rather than wait for an answer that never comes.
        for _ in range(4):
            future = client.call_async(GetParameters.Request(names=names))
            if spin_until(node, future.done, 5.0, proc):
                return {n: parameter_value_to_python(v)
                        for n, v in zip(names, future.result().values, strict=True)}
        raise AssertionError(f"{target}/get_parameters: no answer to 4 requests")
    finally:
        node.destroy_client(client)


@pytest.mark.parametrize("order", ["readme", "reversed"])
@pytest.mark.parametrize("name", sorted(OVERRIDES))
def test_command_line_parameter_wins_over_every_params_file(name, order, client_node, tmp_path):
    """A -p beats the node's own block of config/<node>.yaml and of a user's params file, in
    either order of the files and of the -p (rcl alone would keep the files' values), while
    the keys no -p names keep the standard precedence: the last file that sets one wins."""
    key, text, value, other, other_value = OVERRIDES[name]
    own = CONFIG / f"{name.removesuffix('_node')}.yaml"
    block = flatten(ros_parameters(own, name))
    assert key in block and block[key] != value, (own, key)     # the trap is really there
    assert other in block and block[other] != other_value, (own, other)
    extra = tmp_path / "extra.yaml"     # a user's file: the node's block again, set last
    extra.write_text(yaml.safe_dump({name: {"ros__parameters": {key: block[key],
                                                                 other: other_value}}}))
    files = [CONFIG / "robot.yaml", own, extra]
    params = ["-p", f"{key}:={text}"] + (["-p", "num_robots:=1"] if name in MULTI_ROBOT else [])
    if order == "readme":
        args = ["--ros-args", *(x for f in files for x in ("--params-file", str(f))), *params]
    else:   # the -p first, in a section of its own; the files reversed, after a remap
        args = ["--ros-args", *params, "--", "--ros-args", "-r", f"__node:={name}",
                *(x for f in reversed(files) for x in ("--params-file", str(f)))]
    with node_process(name, *args, env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
                      log=tmp_path / "node.log") as proc:
        got = _get_parameters(client_node, proc, f"/{name}", [key, other])
    assert got[key] == pytest.approx(value) and type(got[key]) is type(value), \
        (got, (tmp_path / "node.log").read_text())
    assert got[other] == pytest.approx(other_value if order == "readme" else block[other]), got


def test_node_arguments_type_values_as_the_command_line():
    """The -p rules given again to a node (giant_common.ros.node_arguments) are exactly the
    command line's: the same names, values and types rcl gives them as global arguments,
    several --ros-args sections, a '--' end and non-ROS arguments included."""
    import rclpy
    from rclpy.context import Context

    argv = ["prog", "--verbose", "-p", "outside:=1", "--ros-args", "-p", "i:=3", "--param",
            "f:=1e3", "-r", "__ns:=/ns", "-p", "b:=yes", "-p", "s:='5'", "--", "-p", "x:=2",
            "--ros-args", "--log-level", "probe_x:=warn", "--disable-rosout-logs",
            "-p", "a:=[1, 2]", "-p", "n:=[a, b]", "-p", "i:=4"]

    def values(**options) -> dict:
        node = rclpy.create_node(f"probe_{len(options)}", context=ctx,
                                 start_parameter_services=False,
                                 automatically_declare_parameters_from_overrides=True, **options)
        try:
            return {k: p.value for k, p in node.get_parameters_by_prefix("").items()}
        finally:
            node.destroy_node()

    ctx = Context()
    rclpy.init(args=argv, context=ctx)
    try:
        own = values(use_global_arguments=False)       # what rclpy declares by itself
        expected = {k: v for k, v in values().items() if k not in own}
        got = {k: v for k, v in values(use_global_arguments=False,
                                       cli_args=node_arguments(argv)).items() if k not in own}
    finally:
        rclpy.try_shutdown(context=ctx)
    assert expected == {"i": 4, "f": 1000.0, "b": True, "s": "5", "a": [1, 2],
                        "n": ["a", "b"]}, expected
    assert got == expected and {k: type(v) for k, v in got.items()} == \
        {k: type(v) for k, v in expected.items()}

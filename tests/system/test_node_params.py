"""Every node's start-up contract for bad parameters: exit status 2 and one stderr line naming
the parameter and the accepted values (no traceback), and no node idling without a robot.

The real executables are run (as ``ros2 run`` would), with standard ROS argument precedence.
"""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from rosutil import CONFIG, executable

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
    """README: robot.yaml, then the node's file, then -p num_robots: a -p lands in the '/**'
    block, which a node block would override, so the node files must not set num_robots."""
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

"""``ros2 launch`` of the project's launch file with the real launch / launch_ros.

One launch of 3 robots (the package form, from the colcon-installed workspace) is held at
step 0 (``param:=sim.start_paused=true``) so that nothing is missed: the plan is latched,
``ros2 topic echo --once`` of cmd_vel and tracked_clusters subscribe before
``ros2 service call /sim_node/start`` lets the episode run; then every robot's arrival is read
from sim_node's log and Ctrl-C (SIGINT to the process group, as a terminal sends it) must
leave no process. Two short launches of the file itself: a required node that dies ends
the launch, and an argument the config rejects stops it before any node starts.
"""

from __future__ import annotations

import re
import subprocess

import pytest
import yaml
from ros2env import group_alive, stop_group, wait_for

TINY = """name: tiny_circle
description: "3 robots swapping sides of a 4 m circle (ros2 launch tests)"
generator: circle
size: 4.0
robots: 3
params: {radius_frac: 0.5}
"""
START_S = 120.0     # the whole stack up on a loaded 2-core machine (nothing asserts on speed)
EPISODE_S = 120.0
STOP_S = 30.0       # launch's own SIGINT -> SIGTERM -> SIGKILL escalation is 5 s + 5 s


class Launch:
    def __init__(self, proc: subprocess.Popen, log) -> None:
        self.proc, self.log = proc, log

    def text(self) -> str:
        return self.log.read_text(errors="replace")


@pytest.fixture(scope="module")
def launched(ros2, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("launch")
    scenario = tmp / "tiny.yaml"
    scenario.write_text(TINY)
    with ros2.start("ros2", "launch", "giant_bringup", "giant.launch.py", "agents:=3",
                    f"scenario:={scenario}", "clock:=lockstep", "param:=sim.start_paused=true",
                    log=tmp / "launch.log") as proc:
        yield Launch(proc, tmp / "launch.log")


def documents(text: str) -> list:
    return [yaml.safe_load(d) for d in text.split("\n---\n") if d.strip()]


def subscribers(ros2, topic: str) -> int:
    r = ros2.run("ros2", "topic", "info", topic)
    m = re.search(r"Subscription count: (\d+)", r.stdout)
    return int(m.group(1)) if m else -1


def diagnostics(ros2, launched, topic: str) -> str:
    """What the graph and the launch log say, for a failure that DDS discovery could explain:
    the topic's endpoints with their QoS, the nodes, and the log's last lines (did the
    episode run, did robots arrive)."""
    info = ros2.run("ros2", "topic", "info", "-v", topic)
    nodes = ros2.run("ros2", "node", "list")
    return (f"ros2 topic info -v {topic}:\n{info.stdout}{info.stderr}\n"
            f"ros2 node list:\n{nodes.stdout}{nodes.stderr}\n"
            f"launch log (last 4000 characters):\n{launched.text()[-4000:]}")


def test_launch_starts_the_whole_stack(ros2, launched):
    expected = {"/sim_node"} | {f"/robot_{i}/{n}" for i in range(3)
                                for n in ("planner_node", "tracker_node", "local_nav_node")}
    nodes: set[str] = set()

    def all_up() -> bool:
        nodes.clear()
        nodes.update(ros2.run("ros2", "node", "list").stdout.split())
        return expected <= nodes

    assert wait_for(all_up, START_S, launched.proc, period=1.0), (
        f"missing {sorted(expected - nodes)}\n{launched.text()[-4000:]}")
    # the parameter types survive the launch (a quoted 'inf' stays a string)
    r = ros2.run("ros2", "param", "get", "/sim_node", "no_return")
    assert r.returncode == 0 and r.stdout.strip() == "String value is: inf", r.stdout + r.stderr
    r = ros2.run("ros2", "param", "get", "/robot_1/local_nav_node", "sync_inputs")
    assert r.stdout.strip() == "Boolean value is: True", r.stdout + r.stderr
    # the parameter files stay beside the launch's logs, one per node process
    files = {p.name for p in (ros2.tmp / "ros_log").glob("*/params/*.yaml")}   # and latest/
    assert len(files) == 10 and "sim_node.yaml" in files and "tracker_node_robot_2.yaml" in files


def test_plan_is_latched_while_paused(ros2, launched):
    r = ros2.run("ros2", "topic", "echo", "--once", "/robot_0/plan", "nav_msgs/msg/Path",
                 "--no-arr", timeout=START_S)
    assert r.returncode == 0, r.stderr
    (plan,) = documents(r.stdout)
    assert plan["header"]["frame_id"] == "map"
    assert plan["poses"].startswith("<sequence type: geometry_msgs/msg/PoseStamped, length: ")
    assert not plan["poses"].endswith("length: 0>")


def test_start_service_then_echo_once_and_robots_arrive(ros2, launched, tmp_path):
    topics = {"/robot_0/cmd_vel": "geometry_msgs/msg/Twist",
              "/robot_2/tracked_clusters": "sensor_msgs/msg/PointCloud2"}
    before = {t: subscribers(ros2, t) for t in topics}
    echoes = {t: subprocess.Popen(["ros2", "topic", "echo", "--once", t, kind],
                                  env=ros2.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True, start_new_session=True)
              for t, kind in topics.items()}
    try:
        # the echoes must be listening before the episode (5 s of lockstep) runs
        assert wait_for(lambda: all(subscribers(ros2, t) > before[t] for t in topics),
                        START_S, period=0.5)
        r = ros2.run("ros2", "service", "call", "/sim_node/start", "std_srvs/srv/Trigger")
        assert r.returncode == 0, r.stderr
        assert "success=True" in r.stdout and "started with 3 robots" in r.stdout, r.stdout
        out = {}
        for t, p in echoes.items():
            try:
                out[t] = p.communicate(timeout=EPISODE_S)
            except subprocess.TimeoutExpired:
                pytest.fail(f"no {t} within {EPISODE_S} s of the start\n"
                            + diagnostics(ros2, launched, t), pytrace=False)
    finally:
        for p in echoes.values():
            if p.poll() is None:
                stop_group(p, sigint_wait_s=5)
    (cmd,) = documents(out["/robot_0/cmd_vel"][0])
    assert set(cmd) == {"linear", "angular"} and set(cmd["linear"]) == {"x", "y", "z"}
    (cloud,) = documents(out["/robot_2/tracked_clusters"][0])
    assert cloud["header"]["frame_id"] == "robot_2/odom"        # the odometry frame
    assert [f["name"] for f in cloud["fields"]][:2] == ["x", "y"]

    arrived = re.compile(r"\[sim_node\]: (robot_\d) arrived at t=")
    assert wait_for(lambda: set(arrived.findall(launched.text())) >=
                    {"robot_0", "robot_1", "robot_2"}, EPISODE_S, launched.proc), (
        launched.text()[-4000:])
    r = ros2.run("ros2", "service", "call", "/sim_node/start", "std_srvs/srv/Trigger")
    assert "success=False" in r.stdout and "already started" in r.stdout, r.stdout


def test_sigint_ends_the_launch_with_no_process_left(launched):
    assert launched.proc.poll() is None, launched.text()[-4000:]
    stop_group(launched.proc, sigint_wait_s=STOP_S)       # SIGKILL only as a last resort
    text = launched.text()
    # A terminal's Ctrl-C reaches launch and every node at once: launch reports the SIGINT,
    # or, when a node's exit is handled first, the required-node shutdown. Either way the
    # whole launch ends cleanly, which is what the rest checks.
    assert ("user interrupted with ctrl-c (SIGINT)" in text
            or "was required: shutting down launched system" in text), text[-4000:]
    assert "SIGKILL" not in text and "SIGTERM" not in text, text[-4000:]
    assert not group_alive(launched.proc.pid)
    # every node stopped cleanly, none was killed or crashed on the way out
    assert len(re.findall(r"process has finished cleanly", text)) == 10, text[-4000:]


def test_a_required_node_that_dies_ends_the_launch(ros2, tmp_path):
    log = tmp_path / "launch.log"
    with ros2.start("ros2", "launch", "launch/giant.launch.py", "agents:=2",
                    "clock:=realtime", "neighbours:=none", "param:=sim.scenario=atlantis",
                    log=log) as proc:
        assert wait_for(lambda: proc.poll() is not None, START_S), log.read_text()[-4000:]
        assert wait_for(lambda: not group_alive(proc.pid), STOP_S), "processes left behind"
    text = log.read_text()
    assert "unknown scenario 'atlantis'" in text, text[-4000:]
    assert "required node sim_node exited" in text or "process[sim_node-1] was required" in text
    assert re.search(r"\[sim_node-1\]: process has died \[pid \d+, exit code 2", text), text


def test_an_argument_the_config_rejects_stops_the_launch(ros2):
    r = ros2.run("ros2", "launch", "launch/giant.launch.py", "clock:=warp", timeout=START_S)
    text = r.stdout + r.stderr
    assert r.returncode != 0
    error = next((ln for ln in text.splitlines() if "giant.launch.py:" in ln), text)
    assert all(w in error for w in ("clock", "'warp'", "lockstep", "realtime")), error
    assert "process started" not in text

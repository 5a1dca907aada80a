"""giant_topic: list / echo against real processes, the YAML format and hz statistics."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time

import pytest
import yaml
from rosutil import CONFIG, executable, node_process

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import Twist  # noqa: E402
from giant_bringup.msg_yaml import field_of, to_yaml  # noqa: E402
from giant_bringup.topic_tool import RateWindow  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

TIMEOUT_S = 60


def giant_topic(*args: str, timeout: float = TIMEOUT_S) -> subprocess.CompletedProcess:
    return subprocess.run([executable("giant_topic"), *args], capture_output=True, text=True,
                          timeout=timeout + 30)


def documents(text: str) -> list:
    """The YAML messages of `echo` output, separated by '---' lines as ros2 prints them."""
    return [yaml.safe_load(d) for d in text.split("\n---\n") if d.strip()]


class Publisher:
    """A node in this process publishing a known Twist until closed (like a teleop)."""

    def __init__(self, topic: str, v: float, w: float):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("topic_tool_test_pub", context=self.ctx)
        self.pub = self.node.create_publisher(Twist, topic, 10)
        self.msg = Twist()
        self.msg.linear.x, self.msg.angular.z = v, w
        self.node.create_timer(0.1, lambda: self.pub.publish(self.msg))
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=self.ctx)
        ex.add_node(self.node)
        while not self.stop.is_set():
            ex.spin_once(timeout_sec=0.05)
        ex.shutdown()

    def close(self):
        self.stop.set()
        self.thread.join()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def test_echo_once_prints_the_published_twist():
    pub = Publisher("/robot_0/cmd_vel", 0.625, -0.25)
    try:
        r = giant_topic("echo", "/robot_0/cmd_vel", "--once", "--timeout", str(TIMEOUT_S))
    finally:
        pub.close()
    assert r.returncode == 0, r.stderr
    assert r.stdout.rstrip().endswith("---")
    (msg,) = documents(r.stdout)
    assert msg == {"linear": {"x": 0.625, "y": 0.0, "z": 0.0},
                   "angular": {"x": 0.0, "y": 0.0, "z": -0.25}}


def test_list_and_echo_sim_node(tmp_path):
    with node_process("sim_node", "--ros-args", "-p", "agents:=2",
                      log=tmp_path / "sim.log") as sim:
        # Best-effort scans (sensor-data QoS) and the latched map: the QoS must be adapted.
        scan = giant_topic("echo", "robot_1/scan", "--once", "--timeout", str(TIMEOUT_S))
        rng = giant_topic("echo", "/robot_1/scan", "--once", "--field", "range_max",
                          "--timeout", str(TIMEOUT_S))
        grid = giant_topic("echo", "/map", "--once", "--no-arr", "--timeout", str(TIMEOUT_S))
        listing = giant_topic("list", "-t")
        assert sim.poll() is None, (tmp_path / "sim.log").read_text()
    assert scan.returncode == 0, scan.stderr
    (s,) = documents(scan.stdout)
    assert s["header"]["frame_id"] == "robot_1/base_link"
    assert len(s["ranges"]) == 120 and all(x == float("inf") or x <= 3.5 for x in s["ranges"])
    assert documents(rng.stdout) == [3.5]
    (m,) = documents(grid.stdout)
    assert m["header"]["frame_id"] == "map" and m["info"]["resolution"] == pytest.approx(0.05)
    assert m["data"] == f"<sequence<int8>, length: {m['info']['width'] * m['info']['height']}>"
    lines = set(listing.stdout.splitlines())
    assert {"/map [nav_msgs/msg/OccupancyGrid]", "/robot_0/scan [sensor_msgs/msg/LaserScan]",
            "/robot_1/cmd_vel [geometry_msgs/msg/Twist]"} <= lines


def test_echo_errors_name_the_problem():
    r = giant_topic("echo", "/no_such_topic", "--timeout", "1", timeout=1)
    assert r.returncode == 1 and "/no_such_topic: no publisher within 1.0 s" in r.stderr
    odom = Odometry()
    with pytest.raises(ValueError, match="no field 'bogus'.*fields: \\['covariance', 'pose'\\]"):
        field_of(odom, "pose.bogus")


def test_yaml_matches_ros2_topic_echo_format():
    scan = LaserScan()
    scan.header.frame_id = "laser"
    scan.ranges = [1.0] * 130 + [float("inf")]
    text = to_yaml(scan, truncate_length=128)
    plain = yaml.safe_load(text)
    assert list(plain) == ["header", "angle_min", "angle_max", "angle_increment",
                           "time_increment", "scan_time", "range_min", "range_max", "ranges",
                           "intensities"]                     # definition order, as ros2
    assert plain["ranges"] == [1.0] * 128 + ["..."]           # cut after 128, as ros2
    assert "  frame_id: laser\n" in text and "- '...'" in text
    assert yaml.safe_load(to_yaml(scan))["ranges"][-1] == float("inf")   # '.inf'
    assert to_yaml(Twist(), flow_style=True) == (
        "{linear: {x: 0.0, y: 0.0, z: 0.0}, angular: {x: 0.0, y: 0.0, z: 0.0}}")
    assert to_yaml(field_of(scan, "header.frame_id")) == "laser"


def test_rate_window_statistics():
    w = RateWindow(window=3)
    assert w.report() == "no new messages"
    for t in (0.0, 0.1, 0.3, 0.4, 0.5):        # last 3 intervals: 0.2, 0.1, 0.1
        w.add(t)
    text = w.report()
    assert text.startswith("average rate: 7.500\n")
    assert "min: 0.100s max: 0.200s" in text and "window: 4" in text
    assert w.report() == "no new messages"       # nothing since the last line



STALL = """
import sys, time
import rclpy
from giant_bringup import topic_tool
rclpy.try_shutdown = lambda: time.sleep(600)    # a DDS teardown that never returns
sys.exit(topic_tool.main(["list", "--spin-time", "0.5"]))
"""


def test_a_stalled_teardown_ends_the_process_after_the_answer(tmp_path):
    """The answer is delivered and the process ends ``teardown_timeout_s`` after it, with
    status 1 and the stalled stack on stderr, however long the DDS teardown would take."""
    config = tmp_path / "config"
    shutil.copytree(CONFIG, config)
    record = config / "record.yaml"
    text = record.read_text()
    assert "teardown_timeout_s: 10.0" in text
    record.write_text(text.replace("teardown_timeout_s: 10.0", "teardown_timeout_s: 1.0"))
    pub = Publisher("/stall_probe", 0.1, 0.0)
    try:
        start = time.monotonic()
        r = subprocess.run([sys.executable, "-c", STALL], capture_output=True, text=True,
                           env={**os.environ, "GIANT_CONFIG_DIR": str(config)}, timeout=120)
        took = time.monotonic() - start
    finally:
        pub.close()
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    assert "/stall_probe" in r.stdout.split(), r.stdout       # the answer came out first
    assert "Timeout (0:00:01)!" in r.stderr and "in _teardown" in r.stderr, r.stderr
    assert took < 60, took                                    # not the 600 s of the stall

"""local_nav_node round trips: a child process fed from the test process over DDS.

The model is a randomly initialised network exported to a temporary directory (its mean v
is about sigmoid(0) = 0.5, so "driving" and "stopped" are easy to tell apart).
"""

from __future__ import annotations

import math
import os
import struct
import time

import numpy as np
import pytest
import rclpy
import torch
from geometry_msgs.msg import PoseStamped, Twist
from giant_experiments.network import ActorCritic, export_onnx
from giant_local_nav.observation import ObservationConfig
from nav_msgs.msg import Odometry, Path
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosutil import node_process, spin_until
from sensor_msgs.msg import LaserScan, PointCloud2, PointField

CFG = ObservationConfig.default()
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLUSTER_FIELDS = [("x", 0, PointField.FLOAT32), ("y", 4, PointField.FLOAT32),
                  ("z", 8, PointField.FLOAT32), ("vx", 12, PointField.FLOAT32),
                  ("vy", 16, PointField.FLOAT32), ("omega", 20, PointField.FLOAT32),
                  ("id", 24, PointField.UINT32), ("age_s", 28, PointField.FLOAT32),
                  ("pos_std", 32, PointField.FLOAT32), ("vel_std", 36, PointField.FLOAT32)]


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    torch.manual_seed(0)
    return export_onnx(ActorCritic("giant", CFG), tmp_path_factory.mktemp("m") / "giant.onnx")


def clusters(stamp, frame: str, tracks: list[tuple[float, float, float, float]]) -> PointCloud2:
    """The tracker's documented cloud: x, y, z, vx, vy, omega, id, age_s, pos_std, vel_std."""
    msg = PointCloud2()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    msg.height, msg.width = 1, len(tracks)
    msg.fields = [PointField(name=n, offset=o, datatype=d, count=1) for n, o, d in CLUSTER_FIELDS]
    msg.is_bigendian, msg.point_step, msg.row_step, msg.is_dense = False, 40, 40 * len(tracks), True
    msg.data = b"".join(struct.pack("<5ffIfff", x, y, 0.0, vx, vy, 0.0, k, 1.0, 0.05, 0.05)
                        for k, (x, y, vx, vy) in enumerate(tracks))
    return msg


class Feeder:
    """Publishes one robot's inputs and records its cmd_vel."""

    def __init__(self, node, ns: str) -> None:
        self.node, self.ns = node, ns
        self.scan = node.create_publisher(LaserScan, f"/{ns}/scan", qos_profile_sensor_data)
        self.odom = node.create_publisher(Odometry, f"/{ns}/odom", 10)
        self.cloud = node.create_publisher(PointCloud2, f"/{ns}/tracked_clusters", 10)
        self.plan = node.create_publisher(Path, f"/{ns}/plan", LATCHED)
        self.goal = node.create_publisher(PoseStamped, f"/{ns}/goal_pose", LATCHED)
        self.cmds: list[tuple[float, float]] = []
        node.create_subscription(Twist, f"/{ns}/cmd_vel",
                                 lambda m: self.cmds.append((m.linear.x, m.angular.z)), 10)
        self.scans_sent = 0

    def tick(self, odom: bool = True, bad_scan: bool = False,
             wall: float | None = None) -> None:
        """One scan (+ odom, clusters); ``wall``: a wall that far ahead across the front."""
        stamp = self.node.get_clock().now().to_msg()
        if odom:
            o = Odometry()
            o.header.stamp, o.header.frame_id = stamp, f"{self.ns}/odom"
            o.pose.pose.orientation.w = 1.0
            o.twist.twist.linear.x = 0.3
            self.odom.publish(o)
        self.cloud.publish(clusters(stamp, f"{self.ns}/odom", [(1.5, 0.5, -0.3, 0.0)]))
        s = LaserScan()
        s.header.stamp, s.header.frame_id = stamp, f"{self.ns}/base_link"
        s.angle_min, s.angle_increment = -math.radians(135), math.radians(0.75)
        s.angle_max = s.angle_min + 359 * s.angle_increment
        s.range_min, s.range_max = 0.1, 10.0            # a real 360-beam, 270-degree sensor
        r = np.full(360, np.inf, dtype=np.float32)
        r[100:140] = 2.0
        r[200] = np.nan
        if wall is not None:
            a = s.angle_min + s.angle_increment * np.arange(360)
            front = np.cos(a) > 0.5
            r[front] = wall / np.cos(a[front])
        s.ranges = r.tolist()
        if bad_scan:
            s.angle_increment = 0.0
        self.scan.publish(s)
        self.scans_sent += 1

    def send_goal(self, x: float) -> None:
        stamp = self.node.get_clock().now().to_msg()
        path = Path()
        path.header.stamp, path.header.frame_id = stamp, "map"
        for px in np.arange(0.0, x + 1e-9, 0.35):
            ps = PoseStamped()
            ps.header.frame_id = "map"
            ps.pose.position.x, ps.pose.orientation.w = float(px), 1.0
            path.poses.append(ps)
        self.plan.publish(path)
        goal = PoseStamped()
        goal.header.stamp, goal.header.frame_id = stamp, "map"
        goal.pose.position.x, goal.pose.orientation.w = x, 1.0
        self.goal.publish(goal)


def _run(node, feeders, seconds: float, proc, **tick) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for f in feeders:
            f.tick(**tick.get(f.ns, {}))
        spin_until(node, lambda: False, timeout=0.1, proc=proc)


def _within_limits(cmds) -> bool:
    return all(math.isfinite(v) and math.isfinite(w) and 0.0 <= v <= CFG.v_max
               and abs(w) <= CFG.w_max for v, w in cmds)


def test_round_trip_two_robots(model_path, tmp_path) -> None:
    tag = f"{os.getpid()}_{int(time.time() * 1e3) % 100000}"
    a, b = f"lnav_a_{tag}", f"lnav_b_{tag}"
    rclpy.init()
    node = rclpy.create_node(f"test_local_nav_{tag}")
    try:
        fa, fb = Feeder(node, a), Feeder(node, b)
        log = tmp_path / "local_nav.log"
        with node_process("local_nav_node", "--ros-args", "-p", f"model:={model_path}",
                          "-p", f"robot_namespaces:=['{a}', '{b}']", log=log) as proc:
            assert spin_until(node, lambda: node.count_subscribers(f"/{b}/scan") > 0
                              and node.count_publishers(f"/{b}/cmd_vel") > 0, 30.0, proc), \
                log.read_text()
            # 1. no goal and no plan yet: answered, but standing still
            _run(node, [fa, fb], 1.0, proc)
            assert fa.cmds and fb.cmds, log.read_text()
            assert all(c == (0.0, 0.0) for c in fa.cmds + fb.cmds)
            # 2. robot a gets a goal and a plan: it drives within limits, b keeps standing
            fa.send_goal(5.0)
            n_before = len(fa.cmds)
            _run(node, [fa, fb], 1.5, proc)
            driving = fa.cmds[n_before:]
            assert any(v > 0.05 for v, _ in driving), (driving, log.read_text())
            assert _within_limits(fa.cmds) and all(c == (0.0, 0.0) for c in fb.cmds)
            spin_until(node, lambda: False, timeout=0.3, proc=proc)
            assert fa.scans_sent * 0.8 <= len(fa.cmds) <= fa.scans_sent   # once per scan
            # 3. a malformed scan: a stop for that scan, the node lives on
            n_before = len(fa.cmds)
            fa.tick(bad_scan=True)
            assert spin_until(node, lambda: len(fa.cmds) > n_before, 5.0, proc)
            assert fa.cmds[n_before] == (0.0, 0.0) and proc.poll() is None
            # 4. odometry stops: after 0.5 s the commands are zero again
            _run(node, [fa, fb], 1.2, proc, **{a: {"odom": False}})
            spin_until(node, lambda: False, timeout=0.2, proc=proc)
            assert all(c == (0.0, 0.0) for c in fa.cmds[-4:]), fa.cmds[-12:]
            assert proc.poll() is None, log.read_text()
        text = log.read_text()
        assert "stopped (stale_odom)" in text and "rejected message" in text
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_collision_shield_holds_a_robot_at_a_wall(model_path, tmp_path) -> None:
    """A wall 0.22 m ahead (inside robot.radius + safety.shield_margin_m): whatever the
    policy asks, no forward speed goes out, and /diagnostics counts the slowed commands.
    With a 0.5 s patience (a ROS double-array parameter) the deadlock recovery takes over
    and /diagnostics shows it; the wall, always ahead in these scans, still stops it."""
    from diagnostic_msgs.msg import DiagnosticArray

    tag = f"{os.getpid()}_{int(time.time() * 1e3) % 100000}"
    a = f"lnav_w_{tag}"
    rclpy.init()
    node = rclpy.create_node(f"test_local_nav_wall_{tag}")
    try:
        fa = Feeder(node, a)
        slowed: list[int] = []
        recoveries: list[tuple[int, str]] = []

        def on_diag(msg: DiagnosticArray) -> None:
            for st in msg.status:
                values = {kv.key: kv.value for kv in st.values}
                if values.get("robot") == a:
                    slowed.append(int(values["shield_slowed"]))
                    recoveries.append((int(values["recoveries"]), values["recovery_phase"]))

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
        log = tmp_path / "local_nav.log"
        with node_process("local_nav_node", "--ros-args", "-p", f"model:={model_path}",
                          "-p", f"robot_namespaces:=['{a}']", "-p", "diagnostics_period_s:=0.2",
                          "-p", "recovery.patience_s:=[0.5, 0.5]", log=log) as proc:
            assert spin_until(node, lambda: node.count_subscribers(f"/{a}/scan") > 0, 30.0,
                              proc), log.read_text()
            fa.send_goal(5.0)
            _run(node, [fa], 2.0, proc, **{a: {"wall": 0.22}})
            spin_until(node, lambda: False, timeout=0.5, proc=proc)
            moving = [c for c in fa.cmds if c != (0.0, 0.0)]
            assert moving, log.read_text()                    # the robot is not just stopped
            assert all(v == 0.0 for v, _ in fa.cmds), fa.cmds
            assert slowed and slowed[-1] > 0, slowed
            assert recoveries and recoveries[-1][0] >= 1, recoveries
            assert {p for _, p in recoveries} & {"turn", "retreat", "wait"}, recoveries
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_missing_model_fails_at_start_up(tmp_path) -> None:
    log = tmp_path / "missing.log"
    with node_process("local_nav_node", "--ros-args", "-p", "num_robots:=1", "-p",
                      f"model:={tmp_path / 'nope.onnx'}", log=log) as proc:
        rc = proc.wait(timeout=30)
    text = log.read_text()
    assert rc == 2, text
    assert "model file not found" in text and "scans (batch, 3, 120)" in text


def test_mismatched_model_fails_at_start_up(model_path, tmp_path) -> None:
    log = tmp_path / "mismatch.log"
    with node_process("local_nav_node", "--ros-args", "-p", f"model:={model_path}",
                      "-p", "num_robots:=1", "-p", "variant:=no_gp", log=log) as proc:
        rc = proc.wait(timeout=30)
    text = log.read_text()
    assert rc == 2, text
    assert "wrong model interface" in text and "input names" in text

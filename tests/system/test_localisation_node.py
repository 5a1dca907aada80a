"""sim_node publishes amcl_pose, and local_nav_node drives on it (localisation without tf2).

local_nav_node is told to stop until it has a map pose (``before_first_pose: stop``): with
the simulator's amcl_pose it drives; with amcl_pose switched off it only ever sends zero
commands.
"""

from __future__ import annotations

import numpy as np
import pytest
from rosutil import node_process, spin_until

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
NS = "robot_0"


def sim_args(amcl: bool) -> list[str]:
    return ["--ros-args", "-p", "scenario:=circle_eval", "-p", "agents:=1", "-p", "seed:=100001",
            "-p", "odom_drift.enabled:=true", "-p", f"amcl_pose.enabled:={str(amcl).lower()}",
            "-p", "amcl_pose.latency_s:=0.3", "-p", "real_time_factor:=1.0"]


NAV_ARGS = ["--ros-args", "-p", f"robot_namespaces:=['{NS}']", "-p", "neighbour_source:=none",
            "-p", "localisation.pose_topic:=amcl_pose", "-p",
            "localisation.before_first_pose:=stop", "-p", "use_sim_time:=true"]


def run(tmp_path, amcl: bool) -> tuple[list, list, list, list]:
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("localisation_probe", context=ctx)
    fixes, truth, cmds, goals = [], [], [], []
    node.create_subscription(PoseWithCovarianceStamped, f"/{NS}/amcl_pose", fixes.append, 10)
    node.create_subscription(Odometry, f"/{NS}/ground_truth", truth.append, 10)
    node.create_subscription(Twist, f"/{NS}/cmd_vel", cmds.append, 10)
    node.create_subscription(PoseStamped, f"/{NS}/goal_pose", goals.append, LATCHED)
    plan_pub = node.create_publisher(Path, f"/{NS}/plan", LATCHED)
    try:
        with node_process("sim_node", *sim_args(amcl), log=tmp_path / f"sim{amcl}.log") as sim, \
                node_process("local_nav_node", *NAV_ARGS,
                             log=tmp_path / f"nav{amcl}.log") as nav:
            assert spin_until(node, lambda: truth and goals, 30.0, sim), \
                (tmp_path / f"sim{amcl}.log").read_text()
            start = np.array([truth[0].pose.pose.position.x, truth[0].pose.pose.position.y])
            goal = np.array([goals[-1].pose.position.x, goals[-1].pose.position.y])
            path = Path()
            path.header.frame_id = "map"
            for s in np.linspace(0.0, 1.0, 20):     # circle_eval: the straight line is free
                ps = PoseStamped()
                ps.header.frame_id = "map"
                x, y = start + s * (goal - start)
                ps.pose.position.x, ps.pose.position.y = float(x), float(y)
                ps.pose.orientation.w = 1.0
                path.poses.append(ps)
            plan_pub.publish(path)
            spin_until(node, lambda: sum(abs(c.linear.x) > 0.05 for c in cmds) >= 5
                       or nav.poll() is not None, 25.0, sim)
            spin_until(node, lambda: False, 1.0)
            assert nav.poll() is None, (tmp_path / f"nav{amcl}.log").read_text()
            return fixes, truth, cmds, [start, goal]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_sim_amcl_pose_drives_local_nav(tmp_path):
    fixes, truth, cmds, _ = run(tmp_path, amcl=True)
    assert len(fixes) >= 5
    f = fixes[-1]
    assert f.header.frame_id == "map"
    assert f.pose.covariance[0] > 0.0 and f.pose.covariance[35] > 0.0
    # stamped when measured: the true pose of that stamp, within the noise (sigma 3 cm)
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in truth}
    key = (f.header.stamp.sec, f.header.stamp.nanosec)
    assert key in stamps
    t = stamps[key].pose.pose.position
    assert abs(f.pose.pose.position.x - t.x) < 0.2 and abs(f.pose.pose.position.y - t.y) < 0.2
    assert sum(abs(c.linear.x) > 0.05 for c in cmds) >= 5, (tmp_path / "navTrue.log").read_text()


def test_without_a_map_pose_local_nav_stops(tmp_path):
    fixes, _, cmds, _ = run(tmp_path, amcl=False)
    assert not fixes
    assert cmds and all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in cmds)
    assert "not localised" in (tmp_path / "navFalse.log").read_text()

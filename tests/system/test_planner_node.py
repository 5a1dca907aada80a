"""planner_node round trip: a real child process, messages published from this test process.

One node process serves two robots. The test publishes goals and odometry BEFORE the map (a
goal that arrives early must be kept), then a malformed map (must be survived), then the real
/map; robot A gets a plan that ends at its goal and matches the in-process core, robot B (goal
inside a wall) gets an empty Path. Moving A's odometry far off its plan triggers a replan.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from giant_planner.grid import OccupancyMap
from giant_planner.planner import GlobalPlanner
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosutil import node_process, spin_until

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RES = 0.05


def crafted_map() -> np.ndarray:
    """6 x 4 m: border walls, a wall at x = 3 m with a gap at the top, a block at (1, 3)."""
    data = np.zeros((80, 120), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[:60, 60] = 100
    data[55:65, 15:25] = 100
    return data




def grid_msg(data: np.ndarray, stamp) -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.header.frame_id = "map"
    msg.header.stamp = stamp
    msg.info.resolution = RES
    msg.info.height, msg.info.width = data.shape
    msg.info.origin.orientation.w = 1.0
    msg.data = data.ravel().tolist()
    return msg


def pose(x: float, y: float, yaw: float = 0.0) -> PoseStamped:
    p = PoseStamped()
    p.header.frame_id = "map"
    p.pose.position.x, p.pose.position.y = x, y
    p.pose.orientation.z, p.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return p


def odom(ns: str, x: float, y: float) -> Odometry:
    o = Odometry()
    o.header.frame_id = f"{ns}/odom"
    o.child_frame_id = f"{ns}/base_link"
    o.pose.pose.position.x, o.pose.pose.position.y = x, y
    o.pose.pose.orientation.w = 1.0
    return o


def test_planner_node_round_trip(tmp_path):
    tag = f"pt{os.getpid()}"
    a, b = f"{tag}_a", f"{tag}_b"
    rclpy.init()
    try:
        node = rclpy.create_node(f"test_planner_rt_{tag}")
        plans: dict[str, list[Path]] = {a: [], b: []}
        for ns in (a, b):
            node.create_subscription(Path, f"/{ns}/plan", plans[ns].append, LATCHED)
        map_pub = node.create_publisher(OccupancyGrid, "/map", LATCHED)
        goal_pubs = {ns: node.create_publisher(PoseStamped, f"/{ns}/goal_pose", LATCHED)
                     for ns in (a, b)}
        odom_pubs = {ns: node.create_publisher(Odometry, f"/{ns}/odom", 10) for ns in (a, b)}
        where = {a: (1.0, 1.0), b: (1.0, 1.0)}
        node.create_timer(0.1, lambda: [odom_pubs[ns].publish(odom(ns, *where[ns]))
                                        for ns in (a, b)])
        goal_a = pose(5.0, 1.0, yaw=1.0)
        log = tmp_path / "planner_node.log"
        with node_process("planner_node", "--ros-args", "-p", f"robot_namespaces:=[{a}, {b}]",
                          "-p", "replan.distance:=0.5", "-p", "replan.min_interval:=0.2",
                          log=log) as proc:
            # wait until the node has subscribed to everything we publish
            topics = ["/map"] + [f"/{ns}/{t}" for ns in (a, b) for t in ("goal_pose", "odom")]
            assert spin_until(node, lambda: all(node.count_subscribers(t) for t in topics),
                              timeout=20.0, proc=proc), log.read_text()
            # goals before the map: kept, nothing planned yet
            goal_pubs[a].publish(goal_a)
            goal_pubs[b].publish(pose(1.0, 3.0))            # centre of the block
            spin_until(node, lambda: False, timeout=1.0, proc=proc)
            assert proc.poll() is None, log.read_text()
            assert plans[a] == [] and plans[b] == []
            # malformed map: wrong data length; the node must survive and warn
            bad = grid_msg(crafted_map(), node.get_clock().now().to_msg())
            bad.info.width = 119
            map_pub.publish(bad)
            spin_until(node, lambda: False, timeout=1.0, proc=proc)
            assert proc.poll() is None, log.read_text()
            map_pub.publish(grid_msg(crafted_map(), node.get_clock().now().to_msg()))
            got = spin_until(node, lambda: plans[a] and plans[b], timeout=20.0, proc=proc)
            assert got, log.read_text()

            path = plans[a][-1]
            assert path.header.frame_id == "map" and len(path.poses) > 10
            pts = np.array([(p.pose.position.x, p.pose.position.y) for p in path.poses])
            assert tuple(pts[-1]) == (5.0, 1.0)
            assert path.poses[-1].pose.orientation.z == pytest.approx(math.sin(0.5))
            # the same request in-process gives the same points (node = thin adapter)
            core = GlobalPlanner()
            data = crafted_map()
            res32 = float(np.float32(RES))       # OccupancyGrid.info.resolution is a float32
            core.set_map(OccupancyMap.from_flat(data.ravel(), 120, 80, res32, 0.0, 0.0))
            ref = core.plan((1.0, 1.0), (5.0, 1.0))
            assert np.allclose(pts, ref.points, atol=1e-9)
            assert pts[:, 1].max() > 3.0      # it went round the wall through the top gap

            assert plans[b][-1].poses == []    # goal in a wall: empty Path = stop
            assert plans[b][-1].header.frame_id == "map"

            # leave the path by more than replan.distance: a new plan from the new place
            n_before = len(plans[a])
            where[a] = (0.5, 3.6)                 # top-left corner, > 1 m off the plan
            assert spin_until(node, lambda: len(plans[a]) > n_before, timeout=10.0, proc=proc)
            first = plans[a][-1].poses[0].pose.position
            assert math.hypot(first.x - 0.5, first.y - 3.6) < 1e-9
        text = log.read_text()
        assert "info.width" in text and "NO_VALID_PATH" not in text
        assert "GOAL_OCCUPIED" in text
        node.destroy_node()
    finally:
        rclpy.shutdown()


def test_planner_node_single_namespaced_robot(tmp_path):
    """Run namespaced for one robot on relative topics; a failed goal replaces the old plan."""
    ns = f"pt{os.getpid()}_solo"
    rclpy.init()
    try:
        node = rclpy.create_node(f"test_planner_solo_{os.getpid()}")
        plans: list[Path] = []
        node.create_subscription(Path, f"/{ns}/plan", plans.append, LATCHED)
        map_pub = node.create_publisher(OccupancyGrid, "/map", LATCHED)
        goal_pub = node.create_publisher(PoseStamped, f"/{ns}/goal_pose", LATCHED)
        odom_pub = node.create_publisher(Odometry, f"/{ns}/odom", 10)
        node.create_timer(0.1, lambda: odom_pub.publish(odom(ns, 1.0, 1.0)))
        log = tmp_path / "planner_node.log"
        with node_process("planner_node", "--ros-args", "-r", f"__ns:=/{ns}",
                          "--params-file", "config/planner.yaml", log=log) as proc:
            topics = ["/map", f"/{ns}/goal_pose", f"/{ns}/odom"]
            assert spin_until(node, lambda: all(node.count_subscribers(t) for t in topics),
                              timeout=20.0, proc=proc), log.read_text()
            map_pub.publish(grid_msg(crafted_map(), node.get_clock().now().to_msg()))
            wrong = pose(2.0, 1.0)
            wrong.header.frame_id = "odom"                 # malformed: not the map frame
            goal_pub.publish(wrong)
            spin_until(node, lambda: False, timeout=1.0, proc=proc)
            assert plans == [] and proc.poll() is None
            goal_pub.publish(pose(2.0, 1.5))
            assert spin_until(node, lambda: plans and plans[-1].poses, 15.0, proc), log.read_text()
            end = plans[-1].poses[-1].pose.position
            assert (end.x, end.y) == (2.0, 1.5)
            goal_pub.publish(pose(3.0, 1.0))               # on the wall at x = 3 m
            assert spin_until(node, lambda: plans[-1].poses == [], 15.0, proc), log.read_text()
            # a late subscriber sees the latched empty Path, not the stale plan
            late: list[Path] = []
            node.create_subscription(Path, f"/{ns}/plan", late.append, LATCHED)
            assert spin_until(node, lambda: late, 10.0, proc) and late[-1].poses == []
        text = log.read_text()
        assert "header.frame_id = 'odom'" in text and "GOAL_OCCUPIED" in text
        node.destroy_node()
    finally:
        rclpy.shutdown()


def test_robot_namespace_resolution():
    from giant_common.ros import served_namespaces
    from giant_planner.replan import distance_to_path

    from giant_common.config import ConfigError

    assert served_namespaces([], 0, "/robot_0") == [""]          # its own namespace
    assert served_namespaces([], 3) == ["robot_0", "robot_1", "robot_2"]
    assert served_namespaces(["/robot_7/"], 3) == ["robot_7"]    # the list wins
    for bad, words in (("robot_0", "string array"), (["a b"], "ROS name"),
                       (["r", "r"], "unique"), ([], "no robot to serve")):
        with pytest.raises(ConfigError, match=words):
            served_namespaces(bad, 0)
    with pytest.raises(ConfigError, match="num_robots"):
        served_namespaces([], -1)
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    assert distance_to_path((1.0, 0.5), pts) == pytest.approx(0.5)
    assert distance_to_path((3.0, 3.0), pts) == pytest.approx(math.hypot(1.0, 1.0))

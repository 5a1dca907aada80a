"""tracker_node round trip: scans + odometry (+ map) in, PointCloud2 + markers out.

The node runs as its own process (the installed console script); this test publishes the
synthetic scans of a disc moving at a known velocity, with odometry, and checks what comes
back: the cloud's layout, one track with the disc's velocity, and that malformed scans are
survived (warned about) rather than fatal.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from giant_tracker.cloud import unpack  # noqa: E402
from giant_tracker.synthetic import occupancy_from_segments, synthetic_scan  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rosutil import CONFIG, node_process, spin_until  # noqa: E402
from sensor_msgs.msg import LaserScan, PointCloud2  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

WALLS = np.array([[-3.0, -3.0, 3.0, -3.0], [3.0, -3.0, 3.0, 3.0], [3.0, 3.0, -3.0, 3.0],
                  [-3.0, 3.0, -3.0, -3.0]])


def stamp(msg, t: float) -> None:
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int(round((t - int(t)) * 1e9))


def scan_msg(ranges: np.ndarray, t: float, frame: str, inc: float | None = None) -> LaserScan:
    m = LaserScan()
    stamp(m, t)
    m.header.frame_id = frame
    n = len(ranges)
    m.angle_min = -math.pi
    m.angle_increment = 2 * math.pi / n if inc is None else inc
    m.angle_max = m.angle_min + (n - 1) * (2 * math.pi / n)
    m.range_min, m.range_max = 0.0, 3.5
    m.ranges = [float(r) for r in ranges]
    return m


def odom_msg(pose: np.ndarray, t: float, ns: str) -> Odometry:
    m = Odometry()
    stamp(m, t)
    m.header.frame_id = f"{ns}/odom"
    m.child_frame_id = f"{ns}/base_link"
    m.pose.pose.position.x, m.pose.pose.position.y = float(pose[0]), float(pose[1])
    m.pose.pose.orientation.z = math.sin(pose[2] / 2)
    m.pose.pose.orientation.w = math.cos(pose[2] / 2)
    return m


def map_msg() -> OccupancyGrid:
    grid, origin = occupancy_from_segments(WALLS, np.zeros((0, 3)), (-3.5, -3.5, 3.5, 3.5), 0.05)
    m = OccupancyGrid()
    m.header.frame_id = "map"
    m.info.resolution = 0.05
    m.info.height, m.info.width = grid.shape
    m.info.origin.position.x, m.info.origin.position.y = origin
    m.info.origin.orientation.w = 1.0
    m.data = grid.ravel().tolist()
    return m


def test_tracker_node_round_trip(tmp_path) -> None:
    robots = ["robot_0", "robot_1"]
    args = ["--ros-args", "-r", "__node:=tracker_node_rt",
            "--params-file", str(CONFIG / "robot.yaml"),
            "--params-file", str(CONFIG / "tracker.yaml"),
            "-p", f"robot_namespaces:={robots}".replace("'", '"')]
    rclpy.init()
    node = rclpy.create_node("tracker_rt_test")
    try:
        clouds: dict[str, list[PointCloud2]] = {ns: [] for ns in robots}
        markers: list[MarkerArray] = []
        for ns in robots:
            node.create_subscription(PointCloud2, f"/{ns}/tracked_clusters",
                                     lambda m, ns=ns: clouds[ns].append(m), 10)
        node.create_subscription(MarkerArray, "/robot_0/tracked_clusters/markers",
                                 markers.append, 10)
        scan_pub = {ns: node.create_publisher(LaserScan, f"/{ns}/scan", qos_profile_sensor_data)
                    for ns in robots}
        odom_pub = {ns: node.create_publisher(Odometry, f"/{ns}/odom", 10) for ns in robots}
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        map_pub = node.create_publisher(OccupancyGrid, "/map", latched)
        map_pub.publish(map_msg())
        with node_process("tracker_node", *args, log=tmp_path / "tracker_node.log") as proc:
            assert spin_until(node, lambda: all(p.get_subscription_count() > 0
                                                for p in scan_pub.values())
                              and map_pub.get_subscription_count() > 0, 20.0, proc), \
                "tracker_node did not subscribe"
            time.sleep(0.5)  # let the latched map arrive before the first scan
            ego = np.array([-1.5, -1.5, 0.4])
            v = np.array([0.4, 0.3])
            start = np.array([-0.5, -2.0])
            rng = np.random.default_rng(0)
            t0 = 100.0
            for k in range(40):
                t = t0 + 0.1 * k
                c = start + v * 0.1 * k
                disc = np.array([[c[0], c[1], 0.2]])
                r0 = synthetic_scan(ego, discs=disc, segments=WALLS, sigma_frac=0.02, rng=rng,
                                    no_return=math.inf).ranges
                r1 = synthetic_scan(ego, segments=WALLS, no_return=math.inf).ranges
                # robot_0: odometry first; robot_1: the scan first (as giant_sim does), which
                # the node holds until the odometry of the same instant arrives.
                odom_pub["robot_0"].publish(odom_msg(ego, t, "robot_0"))
                scan_pub["robot_0"].publish(scan_msg(r0, t, "robot_0/base_scan"))
                scan_pub["robot_1"].publish(scan_msg(r1, t, "robot_1/base_scan"))
                odom_pub["robot_1"].publish(odom_msg(ego, t, "robot_1"))
                if k == 20:  # malformed: a negative increment must be survived, not fatal
                    scan_pub["robot_0"].publish(scan_msg(r0, t + 0.01, "x", inc=-0.05))
                spin_until(node, lambda: False, 0.1, proc)
            assert spin_until(node, lambda: len(clouds["robot_0"]) >= 35
                              and len(clouds["robot_1"]) >= 35, 10.0, proc), \
                f"clouds received: { {k: len(x) for k, x in clouds.items()} }"
            assert proc.poll() is None, "tracker_node died"
        last = clouds["robot_0"][-1]
        assert last.header.frame_id == "robot_0/odom"
        assert (last.header.stamp.sec, last.header.stamp.nanosec) == (103, 900000000)
        assert [f.name for f in last.fields] == ["x", "y", "z", "vx", "vy", "omega", "id",
                                                 "age_s", "pos_std", "vel_std"]
        assert last.point_step == 40 and last.height == 1 and last.is_dense
        assert not last.is_bigendian and last.row_step == 40 * last.width
        pts = unpack(last.data, last.width, last.point_step, [f.name for f in last.fields],
                     [f.offset for f in last.fields])
        assert len(pts) == 1, f"expected the disc only, got {pts}"
        c = start + v * 3.9
        near = c - 0.2 * (c - ego[:2]) / np.linalg.norm(c - ego[:2])
        assert np.hypot(pts["x"][0] - near[0], pts["y"][0] - near[1]) < 0.15
        assert np.hypot(pts["vx"][0] - v[0], pts["vy"][0] - v[1]) < 0.15
        assert pts["z"][0] == 0.0 and pts["age_s"][0] > 2.0
        ids = {int(unpack(m.data, m.width)["id"][0]) for m in clouds["robot_0"][-15:] if m.width}
        assert len(ids) == 1
        # The walls-only robot gets an (empty) cloud for every scan, stamped with the scan's
        # instant although its odometry came after the scan.
        assert all(m.width == 0 for m in clouds["robot_1"])
        assert clouds["robot_1"][-1].header.stamp.sec == 103
        assert clouds["robot_1"][-1].header.frame_id == "robot_1/odom"
        assert markers and any(mk.type == mk.CYLINDER for mk in markers[-1].markers)
        assert any(mk.type == mk.ARROW for mk in markers[-1].markers)
        log = (tmp_path / "tracker_node.log").read_text()
        assert "angle_increment" in log, "the malformed scan was not reported"
    finally:
        node.destroy_node()
        rclpy.shutdown()

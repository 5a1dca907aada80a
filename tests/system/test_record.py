"""giant_record: MCAP schemas (rosbag2's ros2msg format) and a recording of sim_node read back."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from rosutil import CONFIG, node_process, spin_until

rclpy = pytest.importorskip("rclpy")
mcap_reader = pytest.importorskip("mcap.reader")
from geometry_msgs.msg import Point, PoseStamped  # noqa: E402
from giant_bringup.msgdefs import DELIMITER, full_definition, msg_file_text  # noqa: E402
from giant_bringup.record import start_recorder  # noqa: E402
from giant_sim.occupancy import occupancy_grid  # noqa: E402
from giant_sim.scenarios import load_scenario  # noqa: E402
from mcap.records import Schema  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry, Path  # noqa: E402
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402


def decode(type_name: str, msg):
    """Serialise ``msg`` as DDS does and decode it with mcap_ros2 and our schema only."""
    schema = Schema(id=1, name=type_name, encoding="ros2msg",
                    data=full_definition(type_name).encode())
    return DecoderFactory().decoder_for("cdr", schema)(serialize_message(msg))


def test_definition_is_rosbag2s_ros2msg_layout():
    # rosbag2: the top-level file verbatim, then each dependency once: 80 '=' and "MSG: pkg/T".
    expected = (msg_file_text("geometry_msgs", "Pose")
                + f"\n{DELIMITER}\nMSG: geometry_msgs/Point\n"
                + msg_file_text("geometry_msgs", "Point")
                + f"\n{DELIMITER}\nMSG: geometry_msgs/Quaternion\n"
                + msg_file_text("geometry_msgs", "Quaternion"))
    assert full_definition("geometry_msgs/msg/Pose") == expected
    odom = full_definition("nav_msgs/msg/Odometry")
    names = re.findall(r"^MSG: (\S+)$", odom, flags=re.M)
    assert len(names) == len(set(names))           # every type exactly once, however often used
    assert set(names) == {"std_msgs/Header", "builtin_interfaces/Time",
                          "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose",
                          "geometry_msgs/Point", "geometry_msgs/Quaternion",
                          "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
                          "geometry_msgs/Vector3"}
    assert all(line == "=" * 80 for line in re.findall(r"^=+$", odom, flags=re.M))


def test_schemas_decode_every_field_type():
    scan = LaserScan()
    scan.header.frame_id = "robot_3/base_link"
    scan.header.stamp.sec, scan.header.stamp.nanosec = 12, 500_000_000
    scan.angle_min, scan.angle_increment, scan.range_max = -math.pi, 0.05, 3.5
    scan.ranges = [0.5, float("inf"), 3.25]
    d = decode("sensor_msgs/msg/LaserScan", scan)
    assert d.header.frame_id == "robot_3/base_link" and d.header.stamp.nanosec == 500_000_000
    assert list(d.ranges) == [0.5, float("inf"), 3.25]
    assert d.angle_min == pytest.approx(-math.pi) and d.range_max == pytest.approx(3.5)

    odom = Odometry()
    odom.child_frame_id = "robot_0/base_link"
    odom.pose.pose.position.x, odom.pose.pose.orientation.w = 1.25, 0.5
    odom.pose.covariance = [float(i) for i in range(36)]
    odom.twist.twist.angular.z = -0.75
    d = decode("nav_msgs/msg/Odometry", odom)
    assert d.child_frame_id == "robot_0/base_link" and d.pose.pose.position.x == 1.25
    assert list(d.pose.covariance) == list(range(36)) and d.twist.twist.angular.z == -0.75

    grid = OccupancyGrid()
    grid.info.width, grid.info.height, grid.info.resolution = 3, 2, 0.05
    grid.data = [0, 100, -1, 0, 0, 100]
    d = decode("nav_msgs/msg/OccupancyGrid", grid)
    assert (d.info.width, d.info.height) == (3, 2)
    assert list(d.data) == [0, 100, -1, 0, 0, 100]

    markers = MarkerArray()
    m = Marker(ns="tracks", id=7, type=Marker.ARROW)
    m.points = [Point(x=1.0, y=2.0), Point(x=3.0, y=4.0)]
    markers.markers = [Marker(action=Marker.DELETEALL), m]
    d = decode("visualization_msgs/msg/MarkerArray", markers)
    assert [x.action for x in d.markers] == [Marker.DELETEALL, Marker.ADD]
    assert d.markers[1].ns == "tracks" and d.markers[1].id == 7
    assert [(p.x, p.y) for p in d.markers[1].points] == [(1.0, 2.0), (3.0, 4.0)]

    path = Path()
    path.poses = [PoseStamped() for _ in range(4)]
    path.poses[2].pose.position.y = -2.5
    d = decode("nav_msgs/msg/Path", path)
    assert len(d.poses) == 4 and d.poses[2].pose.position.y == -2.5


class ScanCounter:
    def __init__(self):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("record_test_counter", context=self.ctx)
        self.scans = 0
        self.node.create_subscription(LaserScan, "/robot_0/scan", self._on_scan,
                                      qos_profile_sensor_data)

    def _on_scan(self, _msg):
        self.scans += 1

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def read_back(path):
    decoded: dict[str, list] = {}
    raw: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f, validate_crcs=True,
                                         decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        for _schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            decoded.setdefault(channel.topic, []).append(msg)
            raw.setdefault(channel.topic, []).append(message)
        header = reader.get_header()
    return header, summary, channels, decoded, raw


def test_record_sim_node_and_read_back(tmp_path):
    full, only = tmp_path / "all.mcap", tmp_path / "only.mcap"
    counter = ScanCounter()
    # The recorders start first: topics that appear later must be discovered.
    rec_all = start_recorder(full, log=tmp_path / "all.log")
    rec_only = start_recorder(only, topics=["/map", "robot_0/scan"], log=tmp_path / "only.log")
    try:
        rec_all.wait_started()
        rec_only.wait_started()
        args = ["--ros-args", "--params-file", str(CONFIG / "sim.yaml"), "--params-file",
                str(CONFIG / "robot.yaml"), "-p", "agents:=3", "-p", "seed:=2"]
        with node_process("sim_node", *args, log=tmp_path / "sim.log") as sim:
            # Both recorders (and the counter) subscribed to robot_0's scan: count 20 more.
            assert spin_until(counter.node,
                              lambda: counter.node.count_subscribers("/robot_0/scan") >= 3,
                              timeout=60, proc=sim), (tmp_path / "all.log").read_text()
            start = counter.scans
            assert spin_until(counter.node, lambda: counter.scans >= start + 20, timeout=60,
                              proc=sim)
            code_all = rec_all.stop()          # SIGINT, as Ctrl-C: the file must be complete
            code_only = rec_only.stop()
    finally:
        counter.close()
        rec_all.stop()
        rec_only.stop()
    log = (tmp_path / "all.log").read_text()
    assert code_all == 0 and code_only == 0, log
    assert not list(tmp_path.glob("*.part"))

    header, summary, channels, decoded, raw = read_back(full)
    assert header.profile == "ros2"
    # Everything the recorder received is in the file (its own count, printed at the end).
    printed = int(re.search(r"all\.mcap: (\d+) messages", log).group(1))
    assert summary.statistics.message_count == printed == sum(map(len, raw.values()))
    for topic, msgs in raw.items():          # per channel: sequence 0..n-1, none missing
        assert [m.sequence for m in msgs] == list(range(len(msgs))), topic
        assert summary.statistics.channel_message_counts[channels[topic].id] == len(msgs)

    sc = load_scenario("circle_eval", agents=3, seed=2)
    for i in range(3):
        scans = decoded[f"/robot_{i}/scan"]
        assert len(scans) >= 10
        assert all(type(s).__name__ == "LaserScan" and len(s.ranges) == 120 for s in scans)
        assert scans[-1].header.frame_id == f"robot_{i}/base_link"
        r = np.array(scans[-1].ranges)
        assert np.all((r <= 3.5) | np.isinf(r))
        goal = decoded[f"/robot_{i}/goal_pose"][0].pose.position
        assert (goal.x, goal.y) == pytest.approx(tuple(sc.goals[i]))
        gt = decoded[f"/robot_{i}/ground_truth"][0].pose.pose.position
        assert (gt.x, gt.y) == pytest.approx(tuple(sc.starts[i, :2]), abs=1e-6)
    assert len(decoded["/clock"]) >= 10

    (grid,) = decoded["/map"]                 # latched: recorded although published first
    ref = occupancy_grid(sc.geometry, 0.05)
    assert (grid.info.height, grid.info.width) == ref.shape
    np.testing.assert_array_equal(np.array(grid.data, dtype=np.int8), ref.data.ravel())

    qos = {t: channels[t].metadata["offered_qos_profiles"] for t in ("/map", "/robot_0/scan")}
    assert f"durability: {DurabilityPolicy.TRANSIENT_LOCAL.value}" in qos["/map"]
    assert f"reliability: {ReliabilityPolicy.BEST_EFFORT.value}" in qos["/robot_0/scan"]
    assert summary.schemas[channels["/robot_0/scan"].schema_id].encoding == "ros2msg"
    assert channels["/robot_0/scan"].message_encoding == "cdr"

    _, _, channels_only, decoded_only, _ = read_back(only)
    assert set(channels_only) == {"/map", "/robot_0/scan"}
    assert len(decoded_only["/robot_0/scan"]) >= 10

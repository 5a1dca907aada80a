"""ROS round trips with sim_node running as a separate process."""

import math
import subprocess
import time

import numpy as np
import pytest
from rosutil import CONFIG, executable, node_process, spin_once, spin_until

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from giant_sim.occupancy import occupancy_grid  # noqa: E402
from giant_sim.scenarios import load_scenario  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Probe:
    """A test-side node recording what sim_node publishes for ``n`` robots."""

    def __init__(self, n: int, name: str):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.scans = {i: [] for i in range(n)}
        self.odom = {i: [] for i in range(n)}
        self.gt = {i: [] for i in range(n)}
        self.goals = {}
        self.maps = []
        self.clock = []
        for i in range(n):
            ns = f"/robot_{i}"
            self.node.create_subscription(LaserScan, f"{ns}/scan",
                                          lambda m, i=i: self.scans[i].append(m),
                                          qos_profile_sensor_data)
            self.node.create_subscription(Odometry, f"{ns}/odom",
                                          lambda m, i=i: self.odom[i].append(m), 10)
            self.node.create_subscription(Odometry, f"{ns}/ground_truth",
                                          lambda m, i=i: self.gt[i].append(m), 10)
            self.node.create_subscription(PoseStamped, f"{ns}/goal_pose",
                                          lambda m, i=i: self.goals.__setitem__(i, m), LATCHED)
        self.node.create_subscription(OccupancyGrid, "/map", self.maps.append, LATCHED)
        self.node.create_subscription(Clock, "/clock", self.clock.append, 10)
        self.cmd = [self.node.create_publisher(Twist, f"/robot_{i}/cmd_vel", 10)
                    for i in range(n)]

    def send(self, i: int, v: float, w: float = 0.0) -> None:
        m = Twist()
        m.linear.x, m.angular.z = v, w
        self.cmd[i].publish(m)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)

    def spin_until(self, cond, timeout=20.0, proc=None):
        return spin_until(self.node, cond, timeout, proc)


@pytest.fixture
def probe(request):
    p = Probe(3, f"probe_{request.node.name[:40]}_{int(time.time() * 1000) % 100000}")
    yield p
    p.close()


def test_realtime_round_trip(probe, tmp_path):
    # The shipped parameter files must load as they are (ROS types every value in them).
    args = ["--ros-args", "--params-file", str(CONFIG / "sim.yaml"), "--params-file",
            str(CONFIG / "robot.yaml"), "-p", "agents:=3", "-p", "seed:=1",
            "-p", "real_time_factor:=2.0"]
    with node_process("sim_node", *args, log=tmp_path / "sim.log") as proc:
        assert probe.spin_until(lambda: all(probe.scans[i] for i in range(3)) and probe.maps
                                and len(probe.goals) == 3, proc=proc), (
            (tmp_path / "sim.log").read_text())
        s = probe.scans[0][-1]
        assert len(s.ranges) == 120 and s.range_max == pytest.approx(3.5)
        assert s.angle_min == pytest.approx(-math.pi)
        assert s.angle_increment == pytest.approx(2 * math.pi / 120)
        r = np.array(s.ranges)
        assert np.all((r <= 3.5) | np.isinf(r))  # REP 117: no return is +inf
        sc = load_scenario("circle_eval", agents=3, seed=1)
        m = probe.maps[-1]
        assert (m.info.height, m.info.width) == occupancy_grid(sc.geometry, 0.05).shape
        g = probe.goals[0].pose.position
        assert (g.x, g.y) == pytest.approx(tuple(sc.goals[0]))
        start0 = probe.gt[0][-1].pose.pose.position
        start1 = probe.gt[1][-1].pose.pose.position
        assert (start0.x, start0.y) == pytest.approx(tuple(sc.starts[0, :2]), abs=1e-6)

        # Drive robot 0 forward for about a second of wall time (2 s of sim time).
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            probe.send(0, 0.5)
            spin_once(probe.node, 0.05)
        p0 = probe.gt[0][-1].pose.pose.position
        moved = math.hypot(p0.x - start0.x, p0.y - start0.y)
        assert moved > 0.3
        heading = sc.starts[0, 2]
        assert (p0.x - start0.x) * math.cos(heading) + (p0.y - start0.y) * math.sin(heading) > 0.3
        o = probe.odom[0][-1]
        assert o.header.frame_id == "robot_0/odom" and o.child_frame_id == "robot_0/base_link"
        assert math.hypot(o.pose.pose.position.x - p0.x, o.pose.pose.position.y - p0.y) < 0.25
        p1 = probe.gt[1][-1].pose.pose.position
        assert (p1.x, p1.y) == pytest.approx((start1.x, start1.y), abs=1e-9)

        # NaN commands are ignored; the node survives; the watchdog then stops robot 0.
        for _ in range(5):
            probe.send(0, float("nan"), 0.0)
            spin_once(probe.node, 0.02)
        n_before = len(probe.gt[0])
        assert probe.spin_until(lambda: len(probe.gt[0]) > n_before + 10, proc=proc)
        assert proc.poll() is None
        assert probe.gt[0][-1].twist.twist.linear.x == 0.0


def test_lockstep_advances_only_on_commands(probe, tmp_path):
    args = ["--ros-args", "-p", "agents:=2", "-p", "clock_mode:=lockstep",
            "-p", "lockstep_timeout_s:=30.0", "-p", "noise:=false"]
    with node_process("sim_node", *args, log=tmp_path / "sim.log") as proc:
        assert probe.spin_until(lambda: probe.scans[0] and probe.scans[1] and probe.clock,
                                proc=proc)
        time.sleep(0.5)
        probe.spin_until(lambda: False, timeout=0.5)
        assert probe.clock[-1].clock.sec == 0 and probe.clock[-1].clock.nanosec == 0
        for k in range(1, 6):
            n_scans = len(probe.scans[0])
            probe.send(0, 1.0)
            probe.send(1, 0.0)

            def now():
                c = probe.clock[-1].clock
                return c.sec + c.nanosec * 1e-9

            assert probe.spin_until(lambda n=n_scans, k=k: len(probe.scans[0]) > n
                                    and abs(now() - 0.1 * k) < 1e-6, proc=proc), now()
        # Without further commands the clock stays where it is.
        probe.spin_until(lambda: False, timeout=0.5)
        assert now() == pytest.approx(0.5, abs=1e-6)
        # Robot 0 drove 0.5 m at 1 m/s in exactly 5 steps.
        sc = load_scenario("circle_eval", agents=2, seed=0)
        p = probe.gt[0][-1].pose.pose.position
        assert math.hypot(p.x - sc.starts[0, 0], p.y - sc.starts[0, 1]) == pytest.approx(0.5,
                                                                                          abs=1e-6)


def test_bad_scenario_exits_with_clear_error():
    r = subprocess.run([executable("sim_node"), "--ros-args", "-p", "scenario:=atlantis"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "unknown scenario 'atlantis'" in r.stderr and "doorway_eval" in r.stderr

"""``ros2 run`` of the four nodes, ``ros2 param get/set`` and ``ros2 service call``.

The four nodes are started by hand, as the README shows: sim_node for one robot, held at step
0, and planner, tracker and local_nav in that robot's namespace. A parameter set with
``ros2 param set`` must take effect: sim_node's ``real_time_factor`` retimes its realtime
clock, which a probe node in this process measures on /clock.
"""

from __future__ import annotations

import time

import pytest
from ros2env import wait_for

rclpy = pytest.importorskip("rclpy")
from rosgraph_msgs.msg import Clock  # noqa: E402

START_S = 90.0


class ClockProbe:
    """Sim seconds per wall second on /clock, measured in this process (on the ros2 tools'
    domain, not the session's)."""

    def __init__(self, domain_id: int) -> None:
        from rclpy.executors import SingleThreadedExecutor

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("clock_probe", context=self.ctx)
        self.samples: list[tuple[float, float]] = []
        self.node.create_subscription(Clock, "/clock", self._on_clock, 10)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def _on_clock(self, msg: Clock) -> None:
        self.samples.append((time.monotonic(), msg.clock.sec + msg.clock.nanosec * 1e-9))

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def rate(self, seconds: float) -> float:
        self.spin(1.0)            # what queued up while nobody spun is not this measurement
        self.samples.clear()
        self.spin(seconds)
        assert len(self.samples) >= 2, "no /clock"
        (w0, s0), (w1, s1) = self.samples[0], self.samples[-1]
        return (s1 - s0) / (w1 - w0)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def test_ros2_run_each_node_and_start_the_sim(ros2, tmp_path):
    ns = ["--ros-args", "-r", "__ns:=/robot_0"]
    runs = {"/sim_node": ("giant_sim", "sim_node", "--ros-args", "-p", "agents:=1",
                          "-p", "start_paused:=true"),
            "/robot_0/planner_node": ("giant_planner", "planner_node", *ns),
            "/robot_0/tracker_node": ("giant_tracker", "tracker_node", *ns),
            "/robot_0/local_nav_node": ("giant_local_nav", "local_nav_node", *ns)}
    with ros2.start("ros2", "run", *runs["/sim_node"], log=tmp_path / "sim.log") as sim, \
            ros2.start("ros2", "run", *runs["/robot_0/planner_node"],
                       log=tmp_path / "planner.log"), \
            ros2.start("ros2", "run", *runs["/robot_0/tracker_node"],
                       log=tmp_path / "tracker.log"), \
            ros2.start("ros2", "run", *runs["/robot_0/local_nav_node"],
                       log=tmp_path / "local_nav.log"):
        seen: set[str] = set()

        def all_up() -> bool:
            seen.update(ros2.run("ros2", "node", "list").stdout.split())
            return set(runs) <= seen

        logs = {p.name: p.read_text() for p in tmp_path.glob("*.log")}
        assert wait_for(all_up, START_S, sim, period=1.0), (sorted(set(runs) - seen), logs)
        r = ros2.run("ros2", "service", "call", "/sim_node/start", "std_srvs/srv/Trigger")
        assert r.returncode == 0 and "success=True" in r.stdout, r.stdout + r.stderr
        assert "started with 1 robots" in r.stdout
        # the robot now drives: its commands reach the simulator
        r = ros2.run("ros2", "topic", "echo", "--once", "/robot_0/cmd_vel", timeout=START_S)
        assert r.returncode == 0 and "linear:" in r.stdout, r.stderr
        assert sim.poll() is None, (tmp_path / "sim.log").read_text()
    assert "sim_node" in (tmp_path / "sim.log").read_text()


def test_param_set_takes_effect(ros2, tmp_path):
    with ros2.start("ros2", "run", "giant_sim", "sim_node", "--ros-args", "-p", "agents:=1",
                    "-p", "clock_mode:=realtime", log=tmp_path / "sim.log") as sim:
        probe = ClockProbe(int(ros2.env["ROS_DOMAIN_ID"]))
        try:
            assert wait_for(lambda: (probe.spin(0.2), bool(probe.samples))[1], START_S, sim), (
                (tmp_path / "sim.log").read_text())
            before = probe.rate(3.0)
            r = ros2.run("ros2", "param", "get", "/sim_node", "real_time_factor")
            assert r.stdout.strip() == "Double value is: 1.0", r.stdout + r.stderr
            r = ros2.run("ros2", "param", "set", "/sim_node", "real_time_factor", "0.25")
            assert r.stdout.strip() == "Set parameter successful", r.stdout + r.stderr
            r = ros2.run("ros2", "param", "get", "/sim_node", "real_time_factor")
            assert r.stdout.strip() == "Double value is: 0.25", r.stdout + r.stderr
            after = probe.rate(3.0)
            # a bad value is refused with the reason, and the running value is kept
            r = ros2.run("ros2", "param", "set", "/sim_node", "real_time_factor", "-1.0")
            assert r.stderr.startswith("Setting parameter failed: parameter "
                                       "'real_time_factor' must be"), r.stdout + r.stderr
            r = ros2.run("ros2", "param", "get", "/sim_node", "real_time_factor")
            assert r.stdout.strip() == "Double value is: 0.25"
        finally:
            probe.close()
        assert sim.poll() is None, (tmp_path / "sim.log").read_text()
    # 1x can only be slowed by load; 0.25x is a timer period four times as long
    assert 0.5 < before < 1.3 and after == pytest.approx(0.25, abs=0.08), (before, after)

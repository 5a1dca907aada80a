"""The shared DDS probe: what a simulator-side subscriber hears of every robot's control loop.

``giant_bench e2e`` (one real-time episode) and the fault-tolerance soak (many, against
long-lived nodes) both measure the stack from outside, as the simulator sees it: a probe
node subscribes to every robot's ``scan`` and ``cmd_vel`` and keeps, per message, the DDS
source timestamp and the reception time on the host's one system clock; ``latency``
scores them. The node gets its own rclpy context on a claimed private DDS domain, so no
other run or test hears the stack it measures (or is heard by it). Both tools import this
module; neither imports the other.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from giant_common.domain import claim_domain
from giant_common.robot import shared_params

from giant_bringup.latency import ScanEvent, robot_periods, summarise


class Probe:
    """Scan and cmd_vel timestamps of every robot (subscriber side, like the simulator)."""

    def __init__(self, node: Any, robots: int, dt: float) -> None:
        from geometry_msgs.msg import Twist
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import LaserScan

        self.dt = dt
        self.recording = False
        self.scans: list[list[ScanEvent]] = [[] for _ in range(robots)]
        self.cmds: list[list[int]] = [[] for _ in range(robots)]
        self.moving = [False] * robots
        for i in range(robots):
            node.create_subscription(LaserScan, f"/robot_{i}/scan",
                                     lambda m, info, i=i: self._on_scan(i, m, info),
                                     qos_profile_sensor_data)
            node.create_subscription(Twist, f"/robot_{i}/cmd_vel",
                                     lambda m, info, i=i: self._on_cmd(i, m, info), 10)

    def _on_scan(self, i: int, msg: Any, info: dict) -> None:
        if self.recording:
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            self.scans[i].append(ScanEvent(round(t / self.dt), int(info["source_timestamp"]),
                                           int(info["received_timestamp"])))

    def _on_cmd(self, i: int, msg: Any, info: dict) -> None:
        self.moving[i] = self.moving[i] or msg.linear.x != 0.0
        if self.recording:
            self.cmds[i].append(int(info["received_timestamp"]))

    def clear(self) -> None:
        """Forget what was recorded (a new episode is measured on its own)."""
        for i in range(len(self.scans)):
            self.scans[i], self.cmds[i] = [], []

    def counts(self) -> tuple[int, int]:
        """(scans, commands) recorded: what explains an episode with no latency figure."""
        return sum(len(x) for x in self.scans), sum(len(x) for x in self.cmds)

    def score(self, period_ns: int) -> dict:
        """``latency.summarise`` of everything recorded, ``period_ns`` the wall time of one
        simulator step."""
        per = [robot_periods(self.scans[i], self.cmds[i], period_ns)
               for i in range(len(self.scans))]
        return summarise(per, self.scans, self.counts()[1])


@dataclass
class ProbeNode:
    """A probe with its node, executor, context and claimed domain (``open_probe``)."""

    domain: int
    context: Any
    node: Any
    executor: Any
    probe: Probe

    def spin(self, seconds: float) -> None:
        """Deliver messages for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def open_probe(name: str, robots: int) -> ProbeNode:
    """A probe node named ``name`` for ``robots`` robots on its own context and a private,
    claimed DDS domain (start the stack with ``ROS_DOMAIN_ID=<ProbeNode.domain>``)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    domain = claim_domain()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node(name, context=context, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return ProbeNode(domain, context, node, executor, Probe(node, robots, shared_params().robot.dt))

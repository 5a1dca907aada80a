"""planner_node: the ROS 2 adapter around :class:`giant_planner.planner.GlobalPlanner`.

Subscribes ``/map`` (reliable, transient local) and, per robot, ``<ns>/goal_pose`` (transient
local) and ``<ns>/odom``; publishes ``<ns>/plan`` (nav_msgs/Path in ``map``, transient local).
It plans when a goal arrives (a re-sent goal is a replan request), when a new map arrives, and
when the robot is farther than ``replan.distance`` from its plan. A goal that arrives before the
map or the first odometry is kept and planned as soon as both are there.

An empty Path means "no valid plan": it is published on every failure, so no stale plan stays
latched, and the failure is logged with its Nav2-style code. Malformed messages never stop the
node: they are dropped with a throttled warning that names the field.

One process serves the robots of ``robot_namespaces`` (or robot_0..robot_{num_robots-1}); with
neither it serves one robot in its own namespace (``--ros-args -r __ns:=/robot_0``) on relative
topics, and refuses to start in the root namespace (``giant_common.ros``). Odometry poses
are taken as ``map`` poses unless ``localisation.pose_topic`` names a
map-pose topic (AMCL's ``amcl_pose``): then they are corrected by it as tf's map -> odom would
(:mod:`giant_common.ros_localisation`; there is no tf2 on this project's wheels).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from geometry_msgs.msg import PoseStamped
from giant_common.ros import (
    declare_parameters,
    declare_robots,
    latched_qos,
    run,
    set_yaw,
    topic,
    yaw_of,
)
from giant_common.ros_localisation import localisation_setup
from giant_common.throttle import Throttle
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.node import Node

from giant_planner.errors import MapError, PlanErrorCode, PlanningError
from giant_planner.grid import OccupancyMap
from giant_planner.params import NODE_NAME, NodeSettings, PlannerParams, node_defaults
from giant_planner.planner import GlobalPlanner
from giant_planner.replan import replan_due

LATCHED = latched_qos()
FAIL_LOG_PERIOD_S = 10.0


def occupancy_from_msg(msg: OccupancyGrid, max_cells: int = 0) -> OccupancyMap:
    """nav_msgs/OccupancyGrid -> core map; MapError names the offending field."""
    info = msg.info
    q = info.origin.orientation
    values = (q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values) or max(abs(q.x), abs(q.y), abs(q.z)) > 1e-6 \
            or abs(q.w) < 1e-6:
        raise MapError(f"info.origin.orientation = {values}: only axis-aligned maps are "
                       "supported (identity quaternion)")
    data = np.frombuffer(msg.data, dtype=np.int8) if len(msg.data) else np.zeros(0, np.int8)
    return OccupancyMap.from_flat(data, info.width, info.height, info.resolution,
                                  info.origin.position.x, info.origin.position.y, max_cells)


@dataclass
class Robot:
    """What the node knows about one robot."""

    ns: str
    label: str = ""                         # for log lines: the namespace
    plan_pub: object = None
    goal: PoseStamped | None = None
    position: tuple[float, float] | None = None
    plan: np.ndarray | None = None          # (N, 2) points of the published plan, None if none
    attempted: bool = False                 # planned (or failed) for the current goal
    last_plan_time: float = -math.inf       # node-clock s of the last planning attempt
    last_fail: tuple[str, float] = field(default=("", -math.inf))
    loc: object = None                      # giant_common.ros_localisation.RobotLocalisation


class PlannerNode(Node):
    """Global planner node (see the module docstring)."""

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(NODE_NAME, cli_args=cli_args)   # -p rules: giant_common.ros.run
        values = declare_parameters(self, node_defaults())
        source = f"{NODE_NAME} parameters"
        self.settings = NodeSettings.from_ros(values, source)
        self.frame_id = self.settings.frame_id
        self.planner = GlobalPlanner(PlannerParams.from_ros(values, source))
        names = declare_robots(self)
        self.throttle = Throttle(self.settings.warn_throttle_s)

        self.create_subscription(OccupancyGrid, self.settings.map_topic, self._on_map, LATCHED)
        self.robots: dict[str, Robot] = {}
        localisation = localisation_setup(self)   # map pose from odom + localisation.pose_topic
        for ns in names:
            r = Robot(ns, label=ns or self.get_namespace().strip("/") or "robot")
            r.loc = localisation.robot(self, ns, r.label, self._warn)
            r.plan_pub = self.create_publisher(Path, self._topic(ns, "plan"), LATCHED)
            self.create_subscription(PoseStamped, self._topic(ns, "goal_pose"),
                                     self._bind("goal_pose", self._on_goal, r), LATCHED)
            self.create_subscription(Odometry, self._topic(ns, "odom"),
                                     self._bind("odom", self._on_odom, r), 10)
            self.robots[ns] = r
        p = self.planner.params
        self.get_logger().info(
            f"planning for {[n or self.get_namespace() for n in names]}: inflation radius "
            f"{p.inflation_radius:.3f} m, spacing {p.path_spacing} m, unknown = {p.unknown}")

    # ----------------------------------------------------------------- helpers
    def _clock_s(self) -> float:
        """The node's clock (sim time with use_sim_time): replanning is paced in the robot's
        time, so a lockstep simulation replans at the same steps however fast it runs."""
        return self.get_clock().now().nanoseconds * 1e-9

    @staticmethod
    def _topic(ns: str, name: str) -> str:
        return topic(ns, name)

    def _warn(self, key: str, text: str) -> None:
        """A warning at most once per warn_throttle_s for each key (robot and field)."""
        self.throttle.emit(key, text, self.get_logger().warning)

    def _bind(self, topic: str, fn, r: Robot):
        """A subscription callback for robot ``r`` that guards ``fn``."""
        key = f"{r.label} {topic}"
        return lambda msg: self._guard(key, fn, r, msg)

    def _guard(self, key: str, fn, *args) -> None:
        """Run a callback; a malformed message costs a warning, never the node."""
        try:
            fn(*args)
        except (MapError, ValueError, TypeError, AttributeError) as e:
            self._warn(key, f"dropped {key} message: {e}")
        except Exception as e:  # noqa: BLE001 - a node must not die on one message
            self._warn(key, f"error while handling {key}: {type(e).__name__}: {e}")

    # --------------------------------------------------------------- callbacks
    def _on_map(self, msg: OccupancyGrid) -> None:
        self._guard("map", self._handle_map, msg)

    def _handle_map(self, msg: OccupancyGrid) -> None:
        if msg.header.frame_id != self.frame_id:
            raise MapError(f"header.frame_id = {msg.header.frame_id!r}: the map must be in "
                           f"frame_id {self.frame_id!r}")
        if msg.info.width == 0 and msg.info.height == 0 and len(msg.data) == 0:
            self._clear_map()
            return
        occ = occupancy_from_msg(msg, self.settings.max_map_cells)
        t0 = time.perf_counter()
        if not self.planner.set_map(occ):
            return
        s = occ.spec
        self.get_logger().info(
            f"map {s.width} x {s.height} at {s.resolution:.4g} m prepared in "
            f"{(time.perf_counter() - t0) * 1e3:.1f} ms; replanning every robot with a goal")
        for r in self.robots.values():
            if r.goal is not None and r.position is not None:
                self._plan(r)

    def _clear_map(self) -> None:
        """An empty map (0 x 0) withdraws the map: every robot's plan is void until a map
        comes back, then every robot with a goal is replanned (``_handle_map``)."""
        was = self.planner.has_map
        self.planner.clear_map()
        for r in self.robots.values():
            if r.goal is not None:
                r.plan, r.attempted = None, False
                r.plan_pub.publish(self._path_msg([], r.goal.pose.orientation))
        if was:
            self.get_logger().warning("map withdrawn (0 x 0 OccupancyGrid): published empty "
                                      "plans, robots stop until a map arrives")

    def _withdraw_goal(self, r: Robot) -> None:
        """The robot's goal message was unusable: no goal, an empty Path (stop)."""
        if r.goal is not None or r.plan is not None:
            r.plan_pub.publish(self._path_msg([], r.goal.pose.orientation if r.goal else None))
        r.goal, r.plan, r.attempted = None, None, False

    def _on_goal(self, r: Robot, msg: PoseStamped) -> None:
        p = msg.pose.position
        try:
            if msg.header.frame_id != self.frame_id:
                raise ValueError(f"goal_pose header.frame_id = {msg.header.frame_id!r}: goals "
                                 f"must be in frame_id {self.frame_id!r}")
            if not (math.isfinite(p.x) and math.isfinite(p.y)):
                raise ValueError(f"goal_pose pose.position = ({p.x}, {p.y}): must be finite")
        except ValueError:
            self._withdraw_goal(r)
            raise
        r.goal, r.attempted = msg, False
        if self.planner.has_map and r.position is not None:
            self._plan(r)
        else:
            missing = [w for w, ok in (("/map", self.planner.has_map),
                                       ("odom", r.position is not None)) if not ok]
            self.get_logger().info(f"{r.label}: goal ({p.x:.2f}, {p.y:.2f}) kept until "
                                   f"{' and '.join(missing)} received")

    def _on_odom(self, r: Robot, msg: Odometry) -> None:
        p = msg.pose.pose.position
        if not (math.isfinite(p.x) and math.isfinite(p.y)):
            raise ValueError(f"odom pose.pose.position = ({p.x}, {p.y}): must be finite")
        q = msg.pose.pose.orientation
        s = msg.header.stamp
        x, y, _ = r.loc.map_pose(s.sec + 1e-9 * s.nanosec, (p.x, p.y, yaw_of(q)))
        r.position = (float(x), float(y))
        if r.goal is None or not self.planner.has_map:
            return
        since = self._clock_s() - r.last_plan_time
        # A clock that went back (the simulator restarted) makes every robot due at once:
        # otherwise no replan would come until the new clock passed the old one.
        if replan_due(r.attempted, r.plan, r.position, since, self.settings.replan_distance,
                      self.settings.replan_min_interval):
            self._plan(r)

    # ---------------------------------------------------------------- planning
    def _plan(self, r: Robot) -> None:
        assert r.goal is not None and r.position is not None
        r.attempted, r.last_plan_time = True, self._clock_s()
        g = r.goal.pose
        try:
            try:
                plan = self.planner.plan(r.position, (g.position.x, g.position.y))
            except (ArithmeticError, ValueError) as e:   # e.g. a pose 1e308 m away
                start_bad = not all(abs(c) < 1e15 for c in r.position)
                code = (PlanErrorCode.START_OUTSIDE_MAP if start_bad
                        else PlanErrorCode.GOAL_OUTSIDE_MAP)
                raise PlanningError(code, f"cannot place {'start' if start_bad else 'goal'} "
                                          f"on the map ({e})") from e
        except PlanningError as e:
            r.plan = None
            r.plan_pub.publish(self._path_msg([], g.orientation))
            now = time.monotonic()
            if e.code.name != r.last_fail[0] or now - r.last_fail[1] >= FAIL_LOG_PERIOD_S:
                r.last_fail = (e.code.name, now)
                self.get_logger().error(f"{r.label}: no plan, {e} (published an empty "
                                        "Path: the robot must stop)")
            return
        r.plan, r.last_fail = plan.points, ("", -math.inf)
        r.plan_pub.publish(self._path_msg(plan.points, g.orientation))
        if plan.goal_snapped:
            self.get_logger().info(
                f"{r.label}: goal ({g.position.x:.2f}, {g.position.y:.2f}) is too close to an "
                f"obstacle; the plan ends at the nearest free cell ({plan.goal[0]:.2f}, "
                f"{plan.goal[1]:.2f}) (search.snap_tolerance)")
        self.get_logger().debug(f"{r.label}: plan of {plan.length:.2f} m, "
                                f"{len(plan.points)} points in {plan.planning_time * 1e3:.2f} ms")

    def _path_msg(self, points, goal_orientation) -> Path:
        msg = Path()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        n = len(points)
        for i, (x, y) in enumerate(points):
            ps = PoseStamped()
            ps.header = msg.header
            ps.pose.position.x, ps.pose.position.y = float(x), float(y)
            if i == n - 1:
                ps.pose.orientation = goal_orientation
            else:
                nx, ny = points[i + 1]
                set_yaw(ps.pose.orientation, math.atan2(ny - y, nx - x))
            msg.poses.append(ps)
        return msg


def main(args: list[str] | None = None) -> int:
    """Entry point of ``planner_node`` (exit status: ``giant_common.ros.run``)."""
    return run(PlannerNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())

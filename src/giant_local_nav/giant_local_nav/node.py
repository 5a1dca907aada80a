"""local_nav_node: the GIANT policy for one or many robots, one batched ONNX call per cycle.

Per robot ``<ns>`` it subscribes ``scan`` (sensor-data QoS), ``odom``, ``plan`` and
``goal_pose`` (transient_local), ``tracked_clusters`` and publishes ``cmd_vel`` once per scan.
Scans arriving within ``batch_window_s`` of each other (the simulator publishes all robots'
scans together) are answered by one policy call; when every robot has a pending scan the
batch runs at once. All behaviour lives in ``controller.LocalNavigator`` and, when
``safety.enabled``, the safety layer after it (``safety.SafetyLayer``); this adapter only
converts messages and never lets a malformed one escape a callback: it logs a throttled
warning naming the field and stops that robot.

A wrong model (missing, corrupt, other layout) ends the process at start-up with exit code 2
and a message naming the expected inputs; at run time every failure makes robots stop.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Twist
from giant_common.lidar_beams import beam_layout
from giant_common.lidar_mount import scan_about_centre
from giant_common.robot import shared_params
from giant_common.ros import (
    declare_parameters,
    declare_robots,
    latched_qos,
    run,
    sensor_qos,
    topic,
    yaw_of,
)
from giant_common.ros_localisation import localisation_setup
from giant_common.throttle import Throttle
from giant_planner.params import node_defaults as planner_defaults
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import LaserScan, PointCloud2, PointField

from giant_common.config import from_params, to_params, with_overrides
from giant_local_nav import diagnostics
from giant_local_nav.controller import ERRORS, LocalNavigator, Status
from giant_local_nav.lockstep import InputSync
from giant_local_nav.models import ModelError, resolve_model
from giant_local_nav.observation import ObservationConfig
from giant_local_nav.onnx_policy import OnnxPolicy, expected_signature
from giant_local_nav.params import NODE_NAME, LocalNavParams, local_nav_params
from giant_local_nav.safety import SafetyLayer
from giant_local_nav.validation import check_beam_count, check_frame, check_quaternion

_LATCHED = latched_qos()
# robot.yaml's constants the node declares too (a robot may differ from the fleet's file)
ROBOT_CONSTANTS = ("robot.radius", "robot.v_max", "robot.w_max", "lidar.beams", "lidar.fov_deg",
                   "lidar.range_max", "lidar.frames", "episode.path_horizon",
                   "episode.path_window", "episode.goal_tolerance")
_STALE = (Status.STALE_SCAN, Status.STALE_ODOM, Status.STALE_NEIGHBOURS)
_INPUT_OF_TOPIC = {"scan": "scan", "odom": "odom", "plan": "plan", "goal_pose": "goal",
                   "tracked_clusters": "neighbours"}


def cloud_to_neighbours(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray]:
    """tracked_clusters -> (closest points (K, 2), velocities (K, 2)) in the cloud's frame.

    Needs float32 fields x, y, vx, vy (the tracker's documented layout; others are ignored).
    Raises ValueError naming the problem otherwise.
    """
    n = msg.width * msg.height
    if n == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    fields = {f.name: f for f in msg.fields}
    missing = [k for k in ("x", "y", "vx", "vy") if k not in fields]
    if missing:
        raise ValueError(f"fields: missing {missing} (need float32 x, y, vx, vy)")
    if any(fields[k].datatype != PointField.FLOAT32 for k in ("x", "y", "vx", "vy")):
        raise ValueError("fields: x, y, vx, vy must be FLOAT32")
    bad = [k for k in ("x", "y", "vx", "vy") if fields[k].offset + 4 > msg.point_step]
    if bad:
        raise ValueError(f"fields: offset of {bad} lies beyond point_step {msg.point_step}")
    if msg.point_step < 16 or len(msg.data) < n * msg.point_step:
        raise ValueError(f"data: {len(msg.data)} bytes for {n} points of point_step "
                         f"{msg.point_step}")
    fmt = ">f4" if msg.is_bigendian else "<f4"
    names = ["x", "y", "vx", "vy"]
    dtype = np.dtype({"names": names, "formats": [fmt] * 4,
                      "offsets": [fields[k].offset for k in names],
                      "itemsize": msg.point_step})
    if msg.height > 1 and msg.row_step != msg.width * msg.point_step:
        raise ValueError("row_step: padded multi-row clouds are not supported")
    arr = np.frombuffer(memoryview(msg.data), dtype=dtype, count=n)
    pts = np.stack([arr["x"], arr["y"]], -1).astype(np.float64)
    vel = np.stack([arr["vx"], arr["vy"]], -1).astype(np.float64)
    return pts, vel


class LocalNavNode(Node):
    """ROS adapter of ``LocalNavigator`` for the robots of ``robot_namespaces``."""

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(NODE_NAME, cli_args=cli_args)   # -p rules: giant_common.ros.run
        sp = shared_params()
        p = declare_parameters(self, {
            **to_params(local_nav_params()),
            "frame_id": planner_defaults()["frame_id"],
            **{k: v for k, v in to_params(sp).items() if k in ROBOT_CONSTANTS}})
        source = f"{NODE_NAME} parameters"
        lp = from_params(LocalNavParams, p, source, unknown="ignore")
        sp = with_overrides(sp, {k: p[k] for k in ROBOT_CONSTANTS}, source)
        namespaces = declare_robots(self)
        cfg = ObservationConfig(
            beams=sp.lidar.beams, fov_deg=sp.lidar.fov_deg, range_max=sp.lidar.range_max,
            frames=sp.lidar.frames, horizon=sp.episode.path_horizon,
            goal_distance_clip=lp.goal_distance_clip, max_neighbours=lp.max_neighbours,
            v_max=sp.robot.v_max, w_max=sp.robot.w_max, path_window=sp.episode.path_window)
        try:
            path = resolve_model(lp.model, lp.variant)
        except ModelError as e:
            raise ModelError(f"{e}; a {lp.variant!r} model must have "
                             f"{expected_signature(cfg, lp.variant)}") from e
        self.policy = OnnxPolicy(path, cfg, lp.variant, threads=lp.onnx_threads)
        self.namespaces = namespaces
        n = len(self.namespaces)
        self.nav = LocalNavigator.from_params(   # as the evaluation builds it (giant_policy)
            lp, n, self.policy, cfg, robot=replace(
                sp.robot, v_max=cfg.v_max, w_max=cfg.w_max),
            goal_tolerance=sp.episode.goal_tolerance)
        # after the policy, on the navigator's resampled scans (the model's beam layout)
        self.safety = SafetyLayer.from_params(
            lp, n, radius=sp.robot.radius, w_max=cfg.w_max, lidar=cfg.lidar,
            names=[self._name(i).strip("/") for i in range(n)])
        self.frame_id = str(p["frame_id"])      # goals and plans must be in it (the planner's)
        self.odom_frames = [""] * n             # tracked_clusters must be in the odometry's
        # map pose from odometry and localisation.pose_topic; scans of an off-centre LiDAR
        # re-binned about the centre into the model's beam layout (giant_common.lidar_mount)
        self.localisation = localisation_setup(self)
        self.locs: list = [None] * n
        a0, inc, _ = beam_layout(cfg.lidar)
        self.scan_layout = (a0, inc, cfg.beams)
        self.throttle = Throttle(lp.warn_throttle_s)
        self.window = lp.batch_window_s
        self.stale_timeout = lp.stale_timeout_s
        self.pending: set[int] = set()
        self.moving = [False] * n
        self.last_status: list[Status | None] = [None] * n
        # Lockstep: hold each scan until the odometry and clusters of its stamp are in.
        self.sync = (InputSync(n, lp.sync_timeout_s, self.nav.use_neighbours)
                     if lp.sync_inputs else None)
        self.subs: list[dict] = [{} for _ in range(n)]
        self.inputs_seen = [False] * n
        self.pubs = [self._connect(i, ns) for i, ns in enumerate(self.namespaces)]
        self.diag_pub = self.create_publisher(DiagnosticArray, diagnostics.TOPIC, 10)
        # Wall-clock timers: with use_sim_time a ROS-time timer stops when the simulator waits
        # for this node's answers (lockstep), and the batch window and timeouts are wall times.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(max(self.window, 0.01), self._on_timer, clock=steady)
        self.create_timer(lp.diagnostics_period_s, self._publish_diagnostics, clock=steady)
        self.get_logger().info(
            f"serving {n} robot(s) {[self._name(i) for i in range(n)]} with {lp.variant} "
            f"model {path} "
            f"(neighbours: {lp.neighbour_source}, safety layer: "
            f"{'on' if self.safety else 'off'})")

    # ---------------------------------------------------------------- helpers
    def _connect(self, i: int, ns: str):
        """Subscriptions of robot ``i``; returns its cmd_vel publisher."""
        def sub(msg_type, name: str, handler, qos) -> None:
            self.subs[i][name] = self.create_subscription(
                msg_type, topic(ns, name), lambda m: self._guard(handler, i, m, name), qos)

        self.locs[i] = self.localisation.robot(self, ns, self._name(i), self._warn)
        sub(LaserScan, "scan", self._on_scan, sensor_qos())
        sub(Odometry, "odom", self._on_odom, 10)
        sub(Path, "plan", self._on_plan, _LATCHED)
        sub(PoseStamped, "goal_pose", self._on_goal, _LATCHED)
        if self.nav.use_neighbours:
            sub(PointCloud2, "tracked_clusters", self._on_clusters, 10)
        return self.create_publisher(Twist, topic(ns, "cmd_vel"), 10)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _stamp(self, stamp) -> float:
        """Message time on the node's clock; an unset stamp counts as 'now'."""
        t = stamp.sec + stamp.nanosec * 1e-9
        return t if t > 0.0 else self._now()

    def _name(self, i: int) -> str:
        return self.namespaces[i] or self.get_namespace()

    def _warn(self, key: str, text: str) -> None:
        """A warning at most once per warn_throttle_s for each robot and topic."""
        self.throttle.emit(key, text, self.get_logger().warning)

    def _guard(self, fn, i: int, msg, topic: str) -> None:
        """Run a callback; a malformed message is a throttled warning and a stop, never a crash.

        The robot's previous input of that kind is forgotten, so it stands still until a
        good message arrives rather than driving on data that the sender just replaced.
        """
        try:
            fn(i, msg)
        except Exception as e:  # the node must survive any message
            key = f"{self._name(i)}/{topic}"
            self._warn(key, f"{key}: rejected message, robot stopped: {e}")
            try:
                self.nav.invalidate(i, _INPUT_OF_TOPIC[topic])
                self._publish(i, 0.0, 0.0)
            except Exception as e2:  # noqa: BLE001 - never escape a callback
                self._warn(key, f"{key}: could not stop the robot: {e2}")
        else:
            self._after_input(i)

    # ---------------------------------------------------------------- callbacks
    def _on_scan(self, i: int, msg: LaserScan) -> None:
        t = self._stamp(msg.header.stamp)
        if self.sync is not None and not self.sync.is_new(i, t):
            return          # lockstep re-send of a scan already answered or held
        raw = np.asarray(msg.ranges, dtype=np.float32)
        # The message as sent must be consistent before it is moved to the robot's centre.
        check_beam_count(raw.shape[-1], float(msg.angle_min), float(msg.angle_increment),
                         float(msg.angle_max))
        ranges, a0, inc = scan_about_centre(
            self.localisation.mount, raw, msg.angle_min,
            msg.angle_increment, msg.range_min, msg.range_max, self.scan_layout)
        self.nav.set_scan(i, ranges, a0, inc, msg.range_min, msg.range_max, t,
                          angle_max=a0 + inc * (len(ranges) - 1))
        if self.sync is not None:
            self.sync.hold(i, t, time.monotonic())   # answered by _after_input
            return
        self.pending.add(i)
        if self.window <= 0.0 or len(self.pending) == self.nav.n:
            self._flush()

    def _on_odom(self, i: int, msg: Odometry) -> None:
        if not msg.header.frame_id:
            raise ValueError("header.frame_id is empty: odometry must name its frame")
        pose = msg.pose.pose
        q = pose.orientation
        check_quaternion("pose.pose.orientation", q.x, q.y, q.z, q.w)
        t = self._stamp(msg.header.stamp)
        xy_yaw = self.locs[i].map_pose(t, (pose.position.x, pose.position.y,
                                            yaw_of(pose.orientation)))
        self.nav.set_odom(i, xy_yaw, (msg.twist.twist.linear.x, msg.twist.twist.angular.z), t)
        self.odom_frames[i] = self.locs[i].frame or msg.header.frame_id

    def _on_plan(self, i: int, msg: Path) -> None:
        check_frame("header.frame_id", msg.header.frame_id, self.frame_id)
        self.nav.set_plan(i, np.array([(ps.pose.position.x, ps.pose.position.y)
                                       for ps in msg.poses], dtype=np.float64).reshape(-1, 2))

    def _on_goal(self, i: int, msg: PoseStamped) -> None:
        check_frame("header.frame_id", msg.header.frame_id, self.frame_id)
        self.nav.set_goal(i, (msg.pose.position.x, msg.pose.position.y))

    def _on_clusters(self, i: int, msg: PointCloud2) -> None:
        if self.odom_frames[i]:      # the tracker publishes in the frame of the odometry
            check_frame("header.frame_id", msg.header.frame_id, self.odom_frames[i])
        pts, vel = cloud_to_neighbours(msg)
        self.nav.set_neighbours(i, pts, vel, self._stamp(msg.header.stamp))

    def _after_input(self, i: int) -> None:
        """After any accepted message: release held lockstep scans whose inputs are complete,
        and announce at once a robot whose goal, plan and odometry have all arrived."""
        if self.sync is not None and self.sync.waiting:
            self.pending.update(self.sync.complete(self.nav.odom_time, self.nav.neighbours_time))
            if self.pending and (self.window <= 0.0 or len(self.pending) == self.nav.n
                                 or self.pending.issuperset(self.sync.waiting)):
                try:
                    self._flush()
                except Exception as e:  # noqa: BLE001 - the timer retries; never crash
                    self.get_logger().error(f"control cycle failed: {e}",
                                            throttle_duration_sec=self.throttle.period_s)
        if not self.inputs_seen[i]:
            nav = self.nav
            self.inputs_seen[i] = bool(not np.isnan(nav.goals[i, 0]) and nav.plans[i] is not None
                                       and not np.isnan(nav.odom_time[i]))
            if self.inputs_seen[i]:
                self._publish_diagnostics()

    def _on_timer(self) -> None:
        if self.pending:
            try:
                self._flush()
            except Exception as e:  # step() already turns policy failures into stops
                self.get_logger().error(f"control cycle failed: {e}",
                                        throttle_duration_sec=self.throttle.period_s)
        if self.sync is not None:      # lockstep inputs that never came: stop, do not wait on
            for i in self.sync.expired(time.monotonic()):
                what = self.sync.missing(i, self.nav.odom_time, self.nav.neighbours_time)
                self.sync.answer([i])
                self._publish(i, 0.0, 0.0)
                self._warn(f"{self._name(i)}/sync", f"{self._name(i)}: no {what or 'input'} "
                           f"with the scan's stamp within sync_timeout_s = "
                           f"{self.sync.timeout_s} s; robot stopped for this step")
                self._report(i, Status.STALE_ODOM if what == "odom" else Status.STALE_NEIGHBOURS)
        age = self._now() - self.nav.scan_time    # scans stopped: do not keep the last command
        for i in np.flatnonzero(~(age <= self.stale_timeout)):
            if self.moving[i]:
                self._publish(int(i), 0.0, 0.0)
                self._report(int(i), Status.STALE_SCAN)

    # ---------------------------------------------------------------- output
    def _flush(self) -> None:
        robots = sorted(self.pending)
        self.pending.clear()
        if self.sync is not None:
            self.sync.answer(robots)
        now = self._now()
        cmds, status = self.nav.step(robots, now)
        if self.safety is not None:
            cmds = self.safety.apply(robots, cmds, self.nav.safety_inputs(robots), now,
                                     halted=np.array([s is not Status.OK for s in status]))
        for i, (v, w), s in zip(robots, cmds, status, strict=True):
            self._publish(i, float(v), float(w))
            self._report(i, s)

    def _publish(self, i: int, v: float, w: float) -> None:
        if not self.context.ok():   # Ctrl-C: the context is gone, a timer may still fire once
            return
        msg = Twist()
        msg.linear.x, msg.angular.z = v, w
        self.pubs[i].publish(msg)
        self.moving[i] = v != 0.0 or w != 0.0

    def _report(self, i: int, s: Status) -> None:
        """Log status changes once (errors throttled, with the running error count)."""
        if s in ERRORS:
            self.get_logger().error(f"{self._name(i)}: policy failed ({s.value}); stopping "
                                    f"(errors so far: {self.nav.errors})",
                                    throttle_duration_sec=self.throttle.period_s)
        elif s is not self.last_status[i]:
            if s in (Status.OK, Status.AT_GOAL):
                self.get_logger().info(f"{self._name(i)}: {s.value}")
            else:
                hint = (f": header.stamp older than {self.stale_timeout} s (publisher and this "
                        "node must share a clock: use_sim_time)" if s in _STALE else "")
                self.get_logger().warning(f"{self._name(i)}: stopped ({s.value}){hint}")
        self.last_status[i] = s

    def _publish_diagnostics(self) -> None:
        """Per-robot status and input readiness on /diagnostics (see ``diagnostics``)."""
        if not self.context.ok():
            return
        nav, out = self.nav, []
        for i in range(nav.n):
            s = self.last_status[i]
            level = (DiagnosticStatus.OK if s in (Status.OK, Status.AT_GOAL) else
                     DiagnosticStatus.ERROR if s in ERRORS else DiagnosticStatus.WARN)
            clusters = self.subs[i].get("tracked_clusters")
            out.append(diagnostics.RobotDiagnostics(
                robot=self._name(i).strip("/"), status=s.value if s else "", level=level,
                goal=not np.isnan(nav.goals[i, 0]),
                plan_points=None if nav.plans[i] is None else len(nav.plans[i]),
                odom=not np.isnan(nav.odom_time[i]),
                scan_publishers=self.subs[i]["scan"].get_publisher_count(),
                clusters_publishers=None if clusters is None else clusters.get_publisher_count(),
                cmd_vel_subscribers=self.pubs[i].get_subscription_count(),
                shield_slowed=0 if self.safety is None else int(self.safety.shielded[i]),
                recoveries=0 if self.safety is None else self.safety.recoveries(i),
                recovering="" if self.safety is None else self.safety.phase(i)))
        self.diag_pub.publish(diagnostics.to_msg(out, self.get_clock().now().to_msg()))

    def stop_all(self) -> None:
        """Zero Twist to every robot (on shutdown: do not leave bases driving)."""
        for i in range(self.nav.n):
            self._publish(i, 0.0, 0.0)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``local_nav_node``: exit 2 on a configuration or model error, and every
    robot sent a zero Twist on the way out (do not leave bases driving)."""
    return run(LocalNavNode, NODE_NAME, args, errors=(ModelError, ValueError),
               on_exit=LocalNavNode.stop_all)


if __name__ == "__main__":
    sys.exit(main())

"""tracker_node: the ROS 2 adapter of :class:`giant_tracker.tracker.Tracker`.

Per robot namespace ``ns`` it subscribes ``/<ns>/scan`` (sensor-data QoS) and
``/<ns>/odom``, and publishes every scan ``/<ns>/tracked_clusters`` (PointCloud2 in the
odometry frame, layout in :mod:`giant_tracker.cloud`; an empty cloud means "no dynamic
neighbours") and ``/<ns>/tracked_clusters/markers`` (a cylinder and a velocity arrow per
track, for RViz). ``/map`` (reliable, transient local), when ``node.use_map`` is true and a
map arrives, becomes every robot's static background; until then static returns are
accumulated.

One process serves the robots named by ``robot_namespaces`` (or ``robot_0`` ..
``robot_{num_robots-1}``); with neither, it serves one robot in its own namespace with
relative topics, and refuses to start in the root namespace (``giant_common.ros``). Every
tunable is a ROS parameter declared with its default from
``config/tracker.yaml`` (the node's --params-file) and ``config/robot.yaml``.

Malformed messages never stop the node: they are dropped with a warning naming the field,
throttled per robot and topic (``node.warn_throttle_s``). An empty (0 x 0) map withdraws
the map: the trackers fall back to accumulating static returns. A scan without odometry
close enough in time is not processed and nothing is published for it -- a consumer then
sees stale data and stops, rather than being told "no neighbours" that nobody checked.
"""

from __future__ import annotations

import math
import sys
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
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
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.node import Node
from sensor_msgs.msg import LaserScan, PointCloud2, PointField
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from giant_tracker import cloud
from giant_tracker.background import MapBackground
from giant_tracker.params import (
    NODE_NAME,
    TrackerParams,
    flat_params,
    load_params,
    with_overrides,
)
from giant_tracker.scan import ScanError, make_scan
from giant_tracker.tracker import StepResult, Tracker

ODOM_BUFFER = 50  # odometry messages kept per robot for matching scan stamps
STAMP_EPS = 1e-4  # s; stamps closer than this are the same instant


def stamp_seconds(t: Time) -> float:
    return float(t.sec) + 1e-9 * float(t.nanosec)


def cloud_message(header: Header, result: StepResult) -> PointCloud2:
    """The tracked_clusters PointCloud2 of one step (width = number of published tracks)."""
    pts = cloud.pack(result.tracks)
    msg = PointCloud2()
    msg.header = header
    msg.height = 1
    msg.width = len(pts)
    msg.fields = [PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in cloud.FIELDS]
    msg.is_bigendian = False
    msg.point_step = cloud.POINT_STEP
    msg.row_step = cloud.POINT_STEP * len(pts)
    msg.data = pts.tobytes()
    msg.is_dense = True
    return msg


def marker_message(header: Header, result: StepResult, radius: float, height: float
                   ) -> MarkerArray:
    """A DELETEALL, then a cylinder at the centre and a velocity arrow for every track."""
    out = MarkerArray()
    clear = Marker()
    clear.header = header
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    for tr in result.tracks:
        hue = (tr.id * 0.618034) % 1.0
        rgb = _hue_rgb(hue)
        cyl = Marker()
        cyl.header = header
        cyl.ns = "tracks"
        cyl.id = 2 * tr.id
        cyl.type = Marker.CYLINDER
        cyl.action = Marker.ADD
        cyl.pose.position.x, cyl.pose.position.y = float(tr.centre[0]), float(tr.centre[1])
        cyl.pose.position.z = 0.5 * height
        cyl.pose.orientation.w = 1.0
        cyl.scale.x = cyl.scale.y = 2.0 * radius
        cyl.scale.z = height
        cyl.color.r, cyl.color.g, cyl.color.b, cyl.color.a = (*rgb, 0.6)
        out.markers.append(cyl)
        arrow = Marker()
        arrow.header = header
        arrow.ns = "velocities"
        arrow.id = 2 * tr.id + 1
        arrow.type = Marker.ARROW
        arrow.action = Marker.ADD
        arrow.pose.orientation.w = 1.0
        z = float(height)
        arrow.points = [Point(x=float(tr.centre[0]), y=float(tr.centre[1]), z=z),
                        Point(x=float(tr.centre[0] + tr.velocity[0]),
                              y=float(tr.centre[1] + tr.velocity[1]), z=z)]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.04, 0.1, 0.1
        arrow.color.r, arrow.color.g, arrow.color.b, arrow.color.a = (*rgb, 1.0)
        out.markers.append(arrow)
    return out


def _hue_rgb(h: float) -> tuple[float, float, float]:
    k = [(n + h * 6.0) % 6.0 for n in (5.0, 3.0, 1.0)]
    return tuple(1.0 - max(0.0, min(x, 4.0 - x, 1.0)) for x in k)  # type: ignore[return-value]


@dataclass
class OdomSample:
    t: float
    pose: np.ndarray
    twist: np.ndarray | None
    frame: str


def odom_at(o: OdomSample, t: float) -> np.ndarray:
    """The odometry pose moved along its own twist to time ``t``.

    Scan and odometry of one instant may arrive in either order; using the previous
    odometry as is would shift every return by v * dt (10 cm at 1 m/s and 10 Hz), enough
    to make walls look like they move.
    """
    if o.twist is None or t == o.t:
        return o.pose
    dt = t - o.t
    v, w = float(o.twist[0]), float(o.twist[1])
    th = o.pose[2] + 0.5 * w * dt
    return np.array([o.pose[0] + v * dt * math.cos(th), o.pose[1] + v * dt * math.sin(th),
                     o.pose[2] + w * dt])


@dataclass
class RobotIO:
    """One served robot: its tracker, odometry buffer and publishers."""

    ns: str
    tracker: Tracker
    cloud_pub: object
    marker_pub: object
    default_frame: str
    odom: deque = field(default_factory=lambda: deque(maxlen=ODOM_BUFFER))
    pending: LaserScan | None = None   # a scan newer than every odometry received so far
    last_stamp: float | None = None    # stamp of the last processed scan ...
    last_cloud: PointCloud2 | None = None  # ... and the cloud published for it
    loc: object = None                 # giant_common.ros_localisation.RobotLocalisation


class TrackerNode(Node):
    """Serves one or several robots; see the module docstring."""

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(NODE_NAME, cli_args=cli_args)   # -p rules: giant_common.ros.run
        self.params = self._declare_params()
        p = self.params
        self.robots: list[RobotIO] = []
        self.throttle = Throttle(p.node.warn_throttle_s)
        # map pose from odometry and localisation.pose_topic (the clusters are then in 'map');
        # returns of an off-centre LiDAR placed exactly through lidar.mount_*
        self.localisation = localisation_setup(self)
        for ns in declare_robots(self):
            prefix = topic(ns, "")
            frame_ns = ns or self.get_namespace().strip("/")
            io = RobotIO(ns=ns or frame_ns, tracker=Tracker(p),
                         cloud_pub=self.create_publisher(PointCloud2,
                                                         prefix + "tracked_clusters", 10),
                         marker_pub=self.create_publisher(MarkerArray,
                                                          prefix + "tracked_clusters/markers", 10),
                         default_frame=f"{frame_ns}/odom" if frame_ns else "odom")
            io.tracker.mount = self.localisation.mount
            io.loc = self.localisation.robot(
                self, ns, io.ns or "robot",
                lambda key, text: self._warn(text, key))
            self.create_subscription(LaserScan, prefix + "scan",
                                     lambda m, io=io: self._on_scan(io, m), sensor_qos())
            self.create_subscription(Odometry, prefix + "odom",
                                     lambda m, io=io: self._on_odom(io, m), 20)
            self.robots.append(io)
        if p.node.use_map:
            self.create_subscription(OccupancyGrid, p.node.map_topic, self._on_map,
                                     latched_qos())
        self.get_logger().info(
            f"tracking for {[r.ns or '(own namespace)' for r in self.robots]}; map "
            f"{'from ' + p.node.map_topic if p.node.use_map else 'not used'}")

    # -- parameters ----------------------------------------------------------------------
    def _declare_params(self) -> TrackerParams:
        defaults = load_params()
        values = declare_parameters(self, flat_params(defaults))
        return with_overrides(defaults, values, f"{NODE_NAME} parameters")

    def _warn(self, text: str, key: str = "") -> None:
        """A warning at most once per node.warn_throttle_s for each key (robot and topic)."""
        self.throttle.emit(key, text, self.get_logger().warning)

    # -- callbacks -----------------------------------------------------------------------
    def _on_odom(self, io: RobotIO, msg: Odometry) -> None:
        try:
            pos, q = msg.pose.pose.position, msg.pose.pose.orientation
            quat = np.array([q.x, q.y, q.z, q.w])
            if not np.all(np.isfinite(quat)) or float(quat @ quat) < 1e-6:
                self._warn(f"[{io.ns}] odom: pose.pose.orientation {quat.tolist()} is not a "
                           "rotation; message dropped", f"{io.ns}/odom")
                return
            pose = np.array([pos.x, pos.y, yaw_of(q)])
            twist = np.array([msg.twist.twist.linear.x, msg.twist.twist.angular.z])
            if not np.all(np.isfinite(pose)):
                self._warn(f"[{io.ns}] odom: pose.pose has non-finite values; message dropped",
                           f"{io.ns}/odom")
                return
            if not np.all(np.isfinite(twist)):
                twist = None
            t = stamp_seconds(msg.header.stamp)
            try:
                pose = io.loc.map_pose(t, pose)
            except ValueError as e:     # not localised: no clusters, so local_nav stops
                self._warn(f"[{io.ns}] odom: {e}; scans not processed", f"{io.ns}/odom")
                return
            io.odom.append(OdomSample(t, pose, twist,
                                      io.loc.frame or msg.header.frame_id or io.default_frame))
        except Exception as e:  # a malformed message must never stop the node
            self._warn(f"[{io.ns}] odom: dropped ({type(e).__name__}: {e})", f"{io.ns}/odom")
            return
        if io.pending is not None and io.odom[-1].t >= stamp_seconds(io.pending.header.stamp) \
                - STAMP_EPS:
            scan, io.pending = io.pending, None
            self._guarded(io, scan)

    def _on_scan(self, io: RobotIO, msg: LaserScan) -> None:
        """Process a scan, or hold it until the odometry of its instant arrives (a simulator
        or driver may publish the scan first); a held scan is processed with extrapolated
        odometry if the next scan comes first."""
        t = stamp_seconds(msg.header.stamp)
        if io.last_stamp is not None and abs(t - io.last_stamp) <= STAMP_EPS:
            # A re-sent scan (lockstep simulator waiting for a late answer): processing it
            # twice would count one measurement as two; answer with the same cloud instead.
            if io.last_cloud is not None:
                io.cloud_pub.publish(io.last_cloud)
            return
        if io.pending is not None and abs(t - stamp_seconds(io.pending.header.stamp)) \
                <= STAMP_EPS:
            return   # the same scan again, still waiting for its odometry
        if io.odom and io.odom[-1].t >= t - STAMP_EPS:
            self._guarded(io, msg)
            return
        if io.pending is not None:
            older, io.pending = io.pending, None
            self._guarded(io, older)
        io.pending = msg

    def _guarded(self, io: RobotIO, msg: LaserScan) -> None:
        try:
            self._process_scan(io, msg)
        except ScanError as e:
            self._warn(f"[{io.ns}] scan rejected: {e}", f"{io.ns}/scan")
        except Exception as e:  # a malformed message must never stop the node
            self._warn(f"[{io.ns}] scan dropped ({type(e).__name__}: {e})", f"{io.ns}/scan")

    def _process_scan(self, io: RobotIO, msg: LaserScan) -> None:
        t = stamp_seconds(msg.header.stamp)
        if not io.odom:
            self._warn(f"[{io.ns}] scan at t={t:.2f}: no odometry received yet; not processed",
                       f"{io.ns}/scan")
            return
        best = min(io.odom, key=lambda o: abs(o.t - t))
        if abs(best.t - t) > self.params.node.odom_max_age_s:
            self._warn(f"[{io.ns}] scan at t={t:.2f}: nearest odometry is {best.t - t:+.2f} s "
                       f"away (node.odom_max_age_s = {self.params.node.odom_max_age_s}); "
                       "not processed", f"{io.ns}/scan")
            return
        ranges = np.frombuffer(msg.ranges, dtype=np.float32).astype(float) \
            if isinstance(msg.ranges, memoryview | bytes) else np.asarray(msg.ranges, float)
        if ranges.size == 0:    # no beams is a broken driver, not "nothing around"
            raise ScanError("ranges: empty; a scan needs at least one beam")
        scan = make_scan(ranges, msg.angle_min, msg.angle_increment, msg.range_min,
                         msg.range_max, msg.angle_max)
        result = io.tracker.step(t, scan, odom_at(best, t), best.twist)
        if result.reset:
            self.get_logger().info(f"[{io.ns}] tracks cleared: {result.reset}")
        header = Header(stamp=msg.header.stamp, frame_id=best.frame)
        io.last_stamp, io.last_cloud = t, cloud_message(header, result)
        io.cloud_pub.publish(io.last_cloud)
        # The markers are for RViz: built and sent only while someone subscribes (building
        # them for nobody was a noticeable share of this node's CPU).
        if io.marker_pub.get_subscription_count() > 0:
            io.marker_pub.publish(marker_message(header, result, self.params.sensor.robot_radius,
                                                 self.params.node.marker_height_m))

    def _on_map(self, msg: OccupancyGrid) -> None:
        try:
            info = msg.info
            w, h = int(info.width), int(info.height)
            if w == 0 and h == 0 and len(msg.data) == 0:
                for io in self.robots:
                    io.tracker.clear_map()
                self.get_logger().info("map withdrawn (0 x 0): accumulating static returns")
                return
            limit = self.params.node.max_map_cells
            if limit and w * h > limit:
                self._warn(f"map: info.width x info.height = {w} x {h} cells exceeds "
                           f"node.max_map_cells = {limit}; ignored", "map")
                return
            data = np.asarray(msg.data, dtype=np.int8)
            if w <= 0 or h <= 0 or data.size != w * h:
                self._warn(f"map: data has {data.size} cells, info says {w} x {h}; ignored",
                           "map")
                return
            yaw = yaw_of(info.origin.orientation)
            if abs(yaw) > 1e-3:
                self._warn(f"map: info.origin is rotated by {yaw:.3f} rad; only axis-aligned "
                           "maps are supported; ignored", "map")
                return
            origin = (info.origin.position.x, info.origin.position.y)
            shared = MapBackground(data.reshape(h, w), float(info.resolution), origin,
                                   self.params.background.occupied_threshold)
            for io in self.robots:
                io.tracker.set_map(shared)
            self.get_logger().info(f"map {w} x {h} at {info.resolution} m/cell received")
        except Exception as e:  # a malformed message must never stop the node
            self._warn(f"map: ignored ({type(e).__name__}: {e})", "map")


def main(args: list[str] | None = None) -> int:
    """Entry point of ``tracker_node`` (exit status: ``giant_common.ros.run``)."""
    return run(TrackerNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())

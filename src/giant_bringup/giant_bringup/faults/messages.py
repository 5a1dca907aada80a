"""Good messages of a small two-robot world, and the table of ways to break them.

Mutations always break a message of ``robot_0``; ``robot_1`` is the bystander that must
keep being served. The world: a 6 x 6 m room (map 120 x 120 at 0.05 m, walls on the
border), ``robot_0`` at (1, 1.5) and ``robot_1`` at (1, 4), both facing +x, goals 3.5 m
ahead. Every
:class:`Mutation` breaks one field of one topic in one way; its ``rejects`` says which
nodes must refuse the message (warn naming the field and stop the robot), the others may
take it but must stay safe. Values are those a DDS peer can really send (the message
setters refuse anything else), chosen from the faults integrators actually meet: empty or
mismatched arrays, NaN/inf/huge numbers, zero or negative resolutions and increments, wrong
or empty frames, stamps going backwards, declared sizes that disagree with the data.
"""

from __future__ import annotations

import array
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from sensor_msgs.msg import LaserScan, PointCloud2, PointField

from giant_tracker import cloud

ROBOTS = ("robot_0", "robot_1")
STARTS = ((1.0, 1.5), (1.0, 4.0))
GOALS = ((4.5, 1.5), (4.5, 4.0))
MAP_SIZE, MAP_RES = 120, 0.05
BEAMS = 120
PLAN_SPACING = 0.3
NAN, INF = float("nan"), float("inf")
FLOAT32_MAX = float(np.finfo(np.float32).max)
STALE_OFFSETS = (-0.05, -1.0, -100.0, -1.0e6, 1.0, 100.0)
"""Stamp offsets (s) from 'now': reordering (-0.05), old or future data."""

# Nodes by short name, as used in Mutation.rejects.
LOCAL_NAV, TRACKER, PLANNER, SIM = "local_nav", "tracker", "planner", "sim"
CONSUMERS = {"scan": (LOCAL_NAV, TRACKER), "odom": (LOCAL_NAV, TRACKER, PLANNER),
             "plan": (LOCAL_NAV,), "goal_pose": (LOCAL_NAV, PLANNER),
             "tracked_clusters": (LOCAL_NAV,), "map": (PLANNER, TRACKER), "cmd_vel": (SIM,)}


def set_stamp(header, t: float) -> None:
    sec = math.floor(t)
    header.stamp.sec = int(sec)
    header.stamp.nanosec = min(int(round((t - sec) * 1e9)), 999_999_999)


# --------------------------------------------------------------------------- good messages
def scan(t: float, robot: int, beams: int = BEAMS) -> LaserScan:
    """A 360-degree scan: no return (+inf) except an obstacle 2 m away on the left."""
    m = LaserScan()
    set_stamp(m.header, t)
    m.header.frame_id = f"{ROBOTS[robot]}/base_link"
    m.angle_min = -math.pi
    m.angle_increment = 2.0 * math.pi / beams
    m.angle_max = m.angle_min + (beams - 1) * m.angle_increment
    m.range_min, m.range_max = 0.0, 3.5
    m.scan_time = 0.1
    r = np.full(beams, np.inf, dtype=np.float32)
    r[beams // 3: beams // 3 + max(1, beams // 24)] = 2.0
    m.ranges = array.array("f", r.tobytes())
    return m


def odom(t: float, robot: int) -> Odometry:
    m = Odometry()
    set_stamp(m.header, t)
    m.header.frame_id = f"{ROBOTS[robot]}/odom"
    m.child_frame_id = f"{ROBOTS[robot]}/base_link"
    m.pose.pose.position.x, m.pose.pose.position.y = STARTS[robot]
    m.pose.pose.orientation.w = 1.0
    m.twist.twist.linear.x = 0.3
    return m


def goal(t: float, robot: int) -> PoseStamped:
    m = PoseStamped()
    set_stamp(m.header, t)
    m.header.frame_id = "map"
    m.pose.position.x, m.pose.position.y = GOALS[robot]
    m.pose.orientation.w = 1.0
    return m


def plan_points(robot: int) -> np.ndarray:
    (x0, y0), (x1, y1) = STARTS[robot], GOALS[robot]
    n = int(math.ceil(math.hypot(x1 - x0, y1 - y0) / PLAN_SPACING)) + 1
    return np.stack([np.linspace(x0, x1, n), np.linspace(y0, y1, n)], axis=-1)


def path(t: float, robot: int, points: np.ndarray | None = None) -> Path:
    m = Path()
    set_stamp(m.header, t)
    m.header.frame_id = "map"
    for x, y in plan_points(robot) if points is None else points:
        ps = PoseStamped()
        ps.header = m.header
        ps.pose.position.x, ps.pose.position.y = float(x), float(y)
        ps.pose.orientation.w = 1.0
        m.poses.append(ps)
    return m


def clusters(t: float, robot: int) -> PointCloud2:
    """The tracker's layout (giant_tracker.cloud) with one robot crossing 1.5 m ahead."""
    x, y = STARTS[robot]
    m = PointCloud2()
    set_stamp(m.header, t)
    m.header.frame_id = f"{ROBOTS[robot]}/odom"
    m.height, m.width = 1, 1
    m.fields = [PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in cloud.FIELDS]
    m.is_bigendian, m.point_step, m.row_step, m.is_dense = False, cloud.POINT_STEP, \
        cloud.POINT_STEP, True
    m.data = struct.pack("<5ffIfff", x + 1.5, y + 0.5, 0.0, -0.3, 0.0, 0.0, 1, 1.0, 0.05, 0.05)
    return m


def occupancy(t: float = 0.0) -> OccupancyGrid:
    grid = np.zeros((MAP_SIZE, MAP_SIZE), dtype=np.int8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 100
    m = OccupancyGrid()
    set_stamp(m.header, t)
    m.header.frame_id = "map"
    m.info.resolution = MAP_RES
    m.info.width = m.info.height = MAP_SIZE
    m.info.origin.orientation.w = 1.0
    m.data = array.array("b", grid.tobytes())
    return m


def twist(v: float = 0.3, w: float = 0.5) -> Twist:
    m = Twist()
    m.linear.x, m.angular.z = v, w
    return m


GOOD: dict[str, Callable[..., Any]] = {
    "scan": scan, "odom": odom, "goal_pose": goal, "plan": path, "tracked_clusters": clusters,
    "map": lambda t, robot=0: occupancy(t), "cmd_vel": lambda t, robot=0: twist(),
}
"""topic -> builder(t, robot) of a good message."""


# --------------------------------------------------------------------------- mutations
@dataclass(frozen=True)
class Mutation:
    """One way of breaking one field: ``apply(msg, value, t)`` returns the broken message."""

    topic: str
    field: str
    values: tuple
    apply: Callable[[Any, Any, float], Any]
    rejects: Callable[[Any], tuple[str, ...]] = lambda v: ()
    keywords: tuple[str, ...] = ()            # the warning must contain one of these
    withdraws: bool = False                   # the map is gone: every robot stops
    label: str = ""
    floats: int = 0            # 32/64: any float of that width is a fair value too (fuzzers)

    def __repr__(self) -> str:
        return f"Mutation({self.name})"

    @property
    def name(self) -> str:
        return f"{self.topic}.{self.label or self.field}"

    @property
    def words(self) -> tuple[str, ...]:
        return self.keywords or (self.field,)


def _scan_layout(m: LaserScan, n: int | None = None, a0: float | None = None,
                 inc: float | None = None) -> LaserScan:
    """Change beam count / angle_min / increment keeping angle_max consistent with them."""
    n = len(m.ranges) if n is None else n
    m.angle_min = m.angle_min if a0 is None else a0
    m.angle_increment = m.angle_increment if inc is None else inc
    am = m.angle_min + (n - 1) * m.angle_increment
    if math.isfinite(am) and abs(am) > FLOAT32_MAX:   # what a float32 field can carry
        am = math.copysign(INF, am)
    m.angle_max = am
    return m


def _ranges(m: LaserScan, r) -> LaserScan:
    m.ranges = array.array("f", np.asarray(r, dtype=np.float32).tobytes())
    return m


def _some_nan(m: LaserScan, fraction: float) -> LaserScan:
    r = np.frombuffer(m.ranges, dtype=np.float32).copy()
    r[: int(round(fraction * len(r)))] = np.nan
    return _ranges(m, r)


def _stamp_offset(m, off: float, t: float):
    set_stamp(m.header, max(t + off, 1e-3))
    return m


def _odom_position(m: Odometry, v: float) -> Odometry:
    m.pose.pose.position.x = v
    return m


def _odom_orientation(m: Odometry, q: tuple) -> Odometry:
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    return m


def _odom_twist(m: Odometry, v: float) -> Odometry:
    m.twist.twist.linear.x = v
    return m


def _plan_shift(m: Path, d: float) -> Path:
    for ps in m.poses:
        ps.pose.position.y += d
    return m


def _plan_value(m: Path, v: float) -> Path:
    m.poses[len(m.poses) // 2].pose.position.x = v
    return m


def _plan_many(m: Path, n: int, t: float) -> Path:
    (x0, y0), (x1, y1) = STARTS[0], GOALS[0]
    return path(t, 0, np.stack([np.linspace(x0, x1, n), np.linspace(y0, y1, n)], axis=-1))


def _goal_position(m: PoseStamped, v: float) -> PoseStamped:
    m.pose.position.x = v
    return m


def _fields(m: PointCloud2, how: str) -> PointCloud2:
    fs = list(m.fields)
    if how == "missing_vy":
        fs = [f for f in fs if f.name != "vy"]
    elif how == "x_float64":
        fs[0] = PointField(name="x", offset=0, datatype=PointField.FLOAT64, count=1)
    elif how == "x_offset_beyond":
        fs[0] = PointField(name="x", offset=1000, datatype=PointField.FLOAT32, count=1)
    m.fields = fs
    return m


def _cloud_xy(m: PointCloud2, v: float) -> PointCloud2:
    data = bytearray(m.data)
    data[0:4] = struct.pack("<f", v)
    m.data = bytes(data)
    return m


def _cloud_attr(name: str):
    def apply(m: PointCloud2, v, t: float) -> PointCloud2:
        if name == "data":
            m.data = bytes(m.data)[:v]
        else:
            setattr(m, name, v)
        return m
    return apply


def _set_frame(m, v, t: float):
    m.header.frame_id = v
    return m


def _map_data_length(m: OccupancyGrid, n: int) -> OccupancyGrid:
    m.data = array.array("b", bytes(n))
    return m


def _map_declared(m: OccupancyGrid, n: int) -> OccupancyGrid:
    m.info.width = m.info.height = n
    return m


def _map_resolution(m: OccupancyGrid, v: float) -> OccupancyGrid:
    m.info.resolution = v
    return m


def _map_origin(m: OccupancyGrid, v: float) -> OccupancyGrid:
    m.info.origin.position.x = v
    return m


def _map_rotation(m: OccupancyGrid, yaw: float) -> OccupancyGrid:
    m.info.origin.orientation.z, m.info.origin.orientation.w = math.sin(yaw / 2), \
        math.cos(yaw / 2)
    return m


def _map_cell(m: OccupancyGrid, v: int) -> OccupancyGrid:
    data = np.frombuffer(m.data, dtype=np.int8).copy()
    data[MAP_SIZE * 10 + 10] = v
    m.data = array.array("b", data.tobytes())
    return m


def _map_zero(m: OccupancyGrid, _v) -> OccupancyGrid:
    m.info.width = m.info.height = 0
    m.data = array.array("b")
    return m


def _twist(attr: str):
    def apply(m: Twist, v: float, t: float) -> Twist:
        vec, comp = attr.split(".")
        setattr(getattr(m, vec), comp, v)
        return m
    return apply


def _finite(v) -> bool:
    return isinstance(v, float) and math.isfinite(v)


def _stale(v: float) -> bool:
    return abs(v) > 0.5


def _t(fn):
    """Adapt ``fn(msg, value)`` to the ``apply(msg, value, t)`` signature."""
    return lambda m, v, t: fn(m, v)


_BOTH_SCAN = (LOCAL_NAV, TRACKER)

MUTATIONS: tuple[Mutation, ...] = (
    # ---- LaserScan
    Mutation("scan", "ranges", (0,), _t(lambda m, v: _scan_layout(_ranges(m, []), 1)),
             lambda v: _BOTH_SCAN, label="empty"),
    Mutation("scan", "ranges", (1, 60, 119, 121, 360),
             _t(lambda m, v: _ranges(m, np.full(v, 2.0))), lambda v: _BOTH_SCAN,
             keywords=("ranges", "angle_max", "angle_increment"), label="length_vs_angle_max"),
    Mutation("scan", "ranges", (NAN, INF, -INF, 1e30, -1.0, 0.0),
             _t(lambda m, v: _ranges(m, np.full(BEAMS, v))),
             lambda v: (LOCAL_NAV,) if math.isnan(v) else (), label="all_beams"),
    Mutation("scan", "ranges", (0.1, 0.5, 0.6, 1.0), _t(_some_nan),
             lambda v: (LOCAL_NAV,) if v > 0.5 else (), label="nan_share"),
    Mutation("scan", "angle_increment", (0.0, -0.0524, NAN, INF, -INF, 1e30, 1e-30),
             _t(lambda m, v: _scan_layout(m, inc=v)),
             lambda v: (_BOTH_SCAN if not _finite(v) or v == 0.0 or abs(v) * BEAMS > 7.0
                        else (TRACKER,) if v < 0 else ()),
             keywords=("angle_increment", "angle_max"), floats=32),
    Mutation("scan", "angle_min", (NAN, INF, -INF, 1e30, -1e30),
             _t(lambda m, v: _scan_layout(m, a0=v)),
             lambda v: () if _finite(v) else _BOTH_SCAN, keywords=("angle_min", "angle_max"),
             floats=32),
    Mutation("scan", "angle_max", (NAN, INF, 0.0, 10.0),
             _t(lambda m, v: setattr(m, "angle_max", v) or m), lambda v: _BOTH_SCAN),
    Mutation("scan", "range_max", (0.0, -1.0, NAN, INF, 1e30),
             _t(lambda m, v: setattr(m, "range_max", v) or m),
             lambda v: () if _finite(v) and v > 0 else _BOTH_SCAN, floats=32),
    Mutation("scan", "range_min", (-1.0, NAN, INF, 3.5, 100.0),
             _t(lambda m, v: setattr(m, "range_min", v) or m),
             lambda v: () if _finite(v) and 0.0 <= v < 3.5 else _BOTH_SCAN,
             keywords=("range_min", "range_max"), floats=32),
    Mutation("scan", "header.frame_id", ("", "wrong_frame", "robot_1/base_link"), _set_frame),
    Mutation("scan", "header.stamp", STALE_OFFSETS, _stamp_offset,
             lambda v: (LOCAL_NAV,) if _stale(v) else ()),
    Mutation("scan", "ranges", (2000, 10_000),
             lambda m, v, t: scan(t, 0, v), label="many_beams"),
    # ---- Odometry
    Mutation("odom", "pose.pose.position", (NAN, INF, -INF, 1e30, -1e30),
             _t(_odom_position),
             lambda v: ((LOCAL_NAV, TRACKER, PLANNER) if not _finite(v)
                        else (LOCAL_NAV,) if not -1.5 < v < 7.0 else ()),   # > 2 m off the plan
             keywords=("pose", "off_plan"), floats=64),
    Mutation("odom", "pose.pose.orientation",
             ((NAN, 0.0, 0.0, 1.0), (0.0, 0.0, INF, 1.0), (0.0, 0.0, 0.0, 0.0),
              (0.0, 0.0, 0.7071, 0.7071), (1e30, 0.0, 0.0, 1.0)),
             _t(_odom_orientation),
             lambda q: ((LOCAL_NAV, TRACKER) if not all(map(math.isfinite, q))
                        or sum(c * c for c in q) < 1e-6 else ()),
             keywords=("orientation",)),
    Mutation("odom", "twist.twist", (NAN, INF, -INF, 1e30), _t(_odom_twist),
             lambda v: () if _finite(v) else (LOCAL_NAV,), keywords=("velocity", "twist"),
             floats=64),
    Mutation("odom", "header.frame_id", ("", "wrong_frame"), _set_frame,
             lambda v: (LOCAL_NAV,)),
    Mutation("odom", "header.stamp", STALE_OFFSETS, _stamp_offset,
             lambda v: (LOCAL_NAV,) if _stale(v) else ()),
    # ---- Path
    Mutation("plan", "poses", (0,), _t(lambda m, v: setattr(m, "poses", []) or m),
             lambda v: (LOCAL_NAV,), keywords=("plan",), label="empty"),
    Mutation("plan", "poses", (NAN, INF, -INF), _t(_plan_value), lambda v: (LOCAL_NAV,),
             keywords=("plan", "poses"), label="value"),
    Mutation("plan", "poses", (0.3, 1.0, 5.0, 1e30), _t(_plan_shift),
             lambda v: (LOCAL_NAV,) if v > 0.6 else (), keywords=("plan",),
             label="old_goal"),
    Mutation("plan", "poses", (5000, 20_000), _plan_many, label="many"),
    Mutation("plan", "header.frame_id", ("", "odom", "robot_0/odom"), _set_frame,
             lambda v: (LOCAL_NAV,)),
    # ---- PoseStamped goal
    Mutation("goal_pose", "pose.position", (NAN, INF, -INF), _t(_goal_position),
             lambda v: () if _finite(v) else (LOCAL_NAV, PLANNER), keywords=("position",),
             floats=64),
    Mutation("goal_pose", "pose.position", (1e30, -1e30, 100.0), _t(_goal_position),
             lambda v: (LOCAL_NAV, PLANNER), keywords=("plan", "goal"), label="far"),
    Mutation("goal_pose", "header.frame_id", ("", "odom"), _set_frame,
             lambda v: (LOCAL_NAV, PLANNER), keywords=("frame_id",)),
    Mutation("goal_pose", "header.stamp", STALE_OFFSETS, _stamp_offset),
    # ---- PointCloud2 tracked_clusters
    Mutation("tracked_clusters", "fields", ("missing_vy", "x_float64", "x_offset_beyond"),
             _t(_fields), lambda v: (LOCAL_NAV,)),
    Mutation("tracked_clusters", "point_step", (0, 8, 15), _cloud_attr("point_step"),
             lambda v: (LOCAL_NAV,), keywords=("point_step", "fields")),
    Mutation("tracked_clusters", "data", (0, 10, 39), _cloud_attr("data"),
             lambda v: (LOCAL_NAV,)),
    Mutation("tracked_clusters", "width", (2, 1000, 2 ** 31), _cloud_attr("width"),
             lambda v: (LOCAL_NAV,), keywords=("data",)),
    Mutation("tracked_clusters", "x", (NAN, INF, -INF), _t(_cloud_xy),
             lambda v: () if _finite(v) else (LOCAL_NAV,), keywords=("x, y",), floats=32),
    Mutation("tracked_clusters", "width", (0,), _cloud_attr("width"), label="empty"),
    Mutation("tracked_clusters", "header.frame_id", ("", "robot_1/odom", "map"), _set_frame,
             lambda v: (LOCAL_NAV,)),
    Mutation("tracked_clusters", "header.stamp", STALE_OFFSETS, _stamp_offset,
             lambda v: (LOCAL_NAV,) if _stale(v) else ()),
    Mutation("tracked_clusters", "is_bigendian", (True,), _cloud_attr("is_bigendian")),
    # ---- OccupancyGrid /map
    Mutation("map", "info.width", (0,), _t(_map_zero), withdraws=True, label="zero_size"),
    Mutation("map", "data", (0, 10, MAP_SIZE ** 2 - 1, MAP_SIZE ** 2 + 5),
             _t(_map_data_length), lambda v: (PLANNER, TRACKER)),
    Mutation("map", "info.width", (10_000,), _t(_map_declared), lambda v: (PLANNER, TRACKER),
             keywords=("width", "data"), label="declared_10000x10000"),
    Mutation("map", "info.resolution", (0.0, -0.05, NAN, INF), _t(_map_resolution),
             lambda v: (PLANNER, TRACKER), keywords=("resolution",)),
    Mutation("map", "info.origin", (NAN, INF, -INF), _t(_map_origin),
             lambda v: (PLANNER, TRACKER), keywords=("origin",)),
    Mutation("map", "info.origin", (0.5, -1.0), _t(_map_rotation),
             lambda v: (PLANNER, TRACKER), keywords=("origin",), label="rotated"),
    Mutation("map", "data", (101, 127, -2, -128), _t(_map_cell), lambda v: (PLANNER,),
             label="cell_value"),
    Mutation("map", "header.frame_id", ("", "odom"), _set_frame, lambda v: (PLANNER,),
             keywords=("frame_id",)),
    # ---- Twist cmd_vel
    Mutation("cmd_vel", "linear.x", (NAN, INF, -INF, 1e30, -1e30, 5.0), _twist("linear.x"),
             lambda v: () if _finite(v) else (SIM,), floats=64),
    Mutation("cmd_vel", "angular.z", (NAN, INF, -INF, 1e30, -1e30), _twist("angular.z"),
             lambda v: () if _finite(v) else (SIM,), floats=64),
    Mutation("cmd_vel", "linear.y", (1e30, NAN), _twist("linear.y")),
)


def mutations_for(node: str) -> tuple[Mutation, ...]:
    """The mutations of the topics ``node`` subscribes."""
    return tuple(m for m in MUTATIONS if node in CONSUMERS[m.topic])


def broken(mutation: Mutation, value: Any, t: float) -> Any:
    """A good message of ``mutation.topic`` for robot_0 at ``t`` with the fault applied."""
    return mutation.apply(GOOD[mutation.topic](t, 0), value, t)


@dataclass
class CaseResult:
    """What one fuzz case showed: ``problems`` empty means every property held."""

    node: str
    mutation: str
    value: Any
    problems: list[str] = field(default_factory=list)
    crashed: bool = False           # an exception escaped a callback

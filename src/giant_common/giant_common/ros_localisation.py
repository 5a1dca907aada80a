"""The map pose and LiDAR mount for a ROS node: one helper for planner_node, tracker_node and
local_nav_node (thin adapter over :mod:`giant_common.localisation` and
:mod:`giant_common.lidar_mount`).

A node calls :func:`localisation_setup` once (it declares ``localisation.*`` and
``lidar.mount_*`` unless the node's loader already did, with robot.yaml's values as defaults)
and :meth:`LocalisationSetup.robot` per served robot: that subscribes the robot's map-pose
topic when ``localisation.pose_topic`` is set, and its :meth:`RobotLocalisation.map_pose`
turns each odometry pose into the map pose -- or raises ``ValueError`` saying why the robot is
not localised, which the nodes already treat as a malformed input: warn, stop that robot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from giant_common.config import from_params
from giant_common.lidar_mount import LidarMount
from giant_common.localisation import Fix, LocalisationParams, MapLocaliser, State
from giant_common.robot import LidarParams, shared_params
from giant_common.ros import topic, yaw_of

MAP_FRAME = "map"
_MOUNT = ("lidar.mount_x", "lidar.mount_y", "lidar.mount_yaw")


def planar_pose(pose, field: str) -> np.ndarray:
    """geometry_msgs/Pose -> (x, y, yaw); ValueError naming ``field`` if unusable."""
    p, q = pose.position, pose.orientation
    quat = np.array([q.x, q.y, q.z, q.w], dtype=float)
    xy = np.array([p.x, p.y], dtype=float)
    if not (np.all(np.isfinite(quat)) and np.all(np.isfinite(xy))):
        raise ValueError(f"{field}: non-finite values")
    if abs(float(quat @ quat) - 1.0) > 0.1:
        raise ValueError(f"{field}.orientation {quat.tolist()}: not a unit quaternion")
    return np.array([xy[0], xy[1], yaw_of(q)])


class RobotLocalisation:
    """One robot's odometry -> map pose in a node."""

    def __init__(self, params: LocalisationParams, label: str) -> None:
        self.localiser = MapLocaliser(params)
        self.enabled = params.enabled
        self.label = label

    @property
    def frame(self) -> str | None:
        """The frame of the poses :meth:`map_pose` returns: ``map`` with a pose topic, else
        None (the odometry's own frame)."""
        return MAP_FRAME if self.enabled else None

    def map_pose(self, t: float, odom_pose: np.ndarray) -> np.ndarray:
        """Map pose of odometry ``odom_pose`` stamped ``t``; ValueError when not localised."""
        if not self.enabled:
            return np.asarray(odom_pose, dtype=float)
        self.localiser.add_odom(t, odom_pose)
        out = self.localiser.to_map(t, odom_pose)
        if out is None:
            s = self.localiser.state(t)
            why = ("no map pose received yet (localisation.before_first_pose: stop)"
                   if s is State.NOT_LOCALISED else
                   f"last map pose {t - self.localiser.correction_time:.1f} s old "
                   f"(localisation.max_correction_age_s = "
                   f"{self.localiser.params.max_correction_age_s})")
            raise ValueError(f"not localised: {why}")
        return out

    def on_map_pose(self, msg) -> Fix:
        """A PoseWithCovarianceStamped from the localiser; ValueError if unusable."""
        if msg.header.frame_id.lstrip("/") != MAP_FRAME:
            raise ValueError(f"header.frame_id = {msg.header.frame_id!r}: the map pose must be "
                             f"in '{MAP_FRAME}'")
        s = msg.header.stamp
        return self.localiser.add_map_pose(s.sec + 1e-9 * s.nanosec,
                                           planar_pose(msg.pose.pose, "pose.pose"))


@dataclass(frozen=True)
class LocalisationSetup:
    """A node's localisation parameters and LiDAR mount."""

    params: LocalisationParams
    mount: LidarMount

    def robot(self, node, ns: str, label: str,
              warn: Callable[[str, str], None]) -> RobotLocalisation:
        """The robot's localisation; subscribes its ``pose_topic`` when one is set.

        ``ns`` is the served namespace ('' = the node's own: relative names), as
        :func:`giant_common.ros.topic` takes it (an absolute pose_topic is kept);
        ``warn(key, text)`` is the node's throttled warning. A bad map pose is dropped with a
        warning, never raised into the executor."""
        from geometry_msgs.msg import PoseWithCovarianceStamped

        loc = RobotLocalisation(self.params, label)
        if loc.enabled:
            name = self.params.pose_topic
            full = name if name.startswith("/") else topic(ns, name)

            def on_msg(msg) -> None:
                try:
                    fix = loc.on_map_pose(msg)
                except Exception as e:  # noqa: BLE001 - a message must never stop the node
                    warn(f"{label}/{name}", f"{label}/{name}: rejected map pose: {e}")
                    return
                if fix in (Fix.TOO_OLD, Fix.OUT_OF_ORDER):
                    warn(f"{label}/{name}", f"{label}/{name}: map pose not used ({fix.value}; "
                         f"{loc.localiser.dropped} so far)")

            node.create_subscription(PoseWithCovarianceStamped, full, on_msg, 10)
        return loc


def localisation_setup(node) -> LocalisationSetup:
    """Declare (if not yet declared) and read ``localisation.*`` and ``lidar.mount_*``;
    ConfigError naming the parameter if a value is unusable."""
    from rcl_interfaces.msg import ParameterDescriptor

    dynamic = ParameterDescriptor(dynamic_typing=True)   # "-p lidar.mount_x:=0" (an int) too
    sp = shared_params()
    defaults = {f"localisation.{k}": v for k, v in vars(sp.localisation).items()}
    defaults.update(zip(_MOUNT, (sp.lidar.mount_x, sp.lidar.mount_y, sp.lidar.mount_yaw),
                        strict=True))
    values = {}
    for name, value in defaults.items():
        if not node.has_parameter(name):
            node.declare_parameter(name, value, dynamic)
        values[name] = node.get_parameter(name).value
    lp = from_params(LocalisationParams, {k.split(".", 1)[1]: v for k, v in values.items()
                                          if k.startswith("localisation.")},
                     f"{node.get_name()} parameters localisation.*")
    lidar = from_params(LidarParams, {**{k: getattr(sp.lidar, k) for k in ("beams", "fov_deg",
                                                                           "range_max")},
                                      **{k.split(".", 1)[1]: values[k] for k in _MOUNT}},
                        f"{node.get_name()} parameters lidar.*", unknown="ignore")
    return LocalisationSetup(lp, LidarMount.of(lidar))

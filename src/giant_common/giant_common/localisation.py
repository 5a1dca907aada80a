"""Map pose from odometry and a map-frame pose topic, as tf's map -> odom correction gives it.

Odometry is smooth and frequent but drifts; a localiser (nav2's AMCL, slam_toolbox) publishes
the map pose (``geometry_msgs/PoseWithCovarianceStamped``) a few times a second, late, and
with jumps. tf combines them through the transform ``map -> odom``: at the stamp ``t`` of a
map pose, ``T_map_odom = T_map_base(t) * inverse(T_odom_base(t))``, and every later odometry
pose is carried into the map by it. Without tf2 on this project's wheels, :class:`MapLocaliser`
does the same for one robot in plain numpy: it keeps a short odometry history, interpolates it
at the map pose's stamp (the localiser is late, so that instant is usually in the past), and
maps each odometry pose through the latest correction.

Edge cases, each with a defined answer rather than a guess:

* no map pose yet: ``before_first_pose`` says whether odometry counts as the map pose (the
  simulator, where odom starts at the map pose) or the robot is not localised and must stop;
* a map pose newer than every odometry is held until odometry reaches its stamp (scan and
  pose of one instant arrive in either order); one older than the history cannot be placed
  and is dropped (counted); one older than the correction in use is out of order, dropped;
* a correction older than ``max_correction_age_s`` (of odometry time) is stale: not
  localised. 0 turns this off, as tf does: AMCL publishes only after the robot has moved
  (``update_min_d``/``update_min_a``), so a time limit would stop a robot that stands still
  for good;
* NaN/inf in a pose raises ``ValueError`` (the caller drops the message).

Poses are ``(x, y, yaw)``; transforms are the same triple read as "rotate by yaw, then
translate by (x, y)".
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from giant_common.config import (
    FINITE_NON_NEGATIVE,
    FINITE_POSITIVE,
    Checked,
    choice,
    param,
)

STAMP_EPS = 1e-4  # s; stamps closer than this are the same instant
BEFORE_FIRST_POSE = ("odom", "stop")


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Angle(s) in [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a * b``: pose ``b`` given in frame ``a``, expressed in ``a``'s parent frame (..., 3)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([a[..., 0] + c * b[..., 0] - s * b[..., 1],
                     a[..., 1] + s * b[..., 0] + c * b[..., 1],
                     wrap_angle(a[..., 2] + b[..., 2])], axis=-1)


def inverse(a: np.ndarray) -> np.ndarray:
    """The inverse transform of ``a`` (..., 3): ``compose(a, inverse(a))`` is the identity."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([-c * a[..., 0] - s * a[..., 1], s * a[..., 0] - c * a[..., 1],
                     wrap_angle(-a[..., 2])], axis=-1)


def interpolate(p0: np.ndarray, p1: np.ndarray, s: float) -> np.ndarray:
    """Pose a fraction ``s`` of the way from ``p0`` to ``p1`` (position linear, yaw the short
    way round): what tf2 does between two stamped transforms."""
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    out = p0 + s * (p1 - p0)
    out[2] = wrap_angle(p0[2] + s * wrap_angle(p1[2] - p0[2]))
    return out


@dataclass(frozen=True)
class LocalisationParams(Checked):
    """How a node turns odometry into the map pose: robot.yaml's ``localisation.*``, shared
    by planner_node, tracker_node and local_nav_node.

    pose_topic: the map-pose topic, relative to the robot's namespace (``amcl_pose``; an
    absolute name such as ``/amcl_pose`` is used as is); "" = odometry is the map pose.
    """

    pose_topic: str = param("", note="'' = odometry is the map pose, e.g. 'amcl_pose'")
    before_first_pose: str = param("odom", check=choice(*BEFORE_FIRST_POSE))
    max_correction_age_s: float = param(0.0, check=FINITE_NON_NEGATIVE, note="0 = never stale")
    history_s: float = param(2.0, check=FINITE_POSITIVE)

    @property
    def enabled(self) -> bool:
        return bool(self.pose_topic)


class Fix(enum.Enum):
    """What became of a map pose given to :meth:`MapLocaliser.add_map_pose`."""

    APPLIED = "applied"          # the correction now in use
    HELD = "held"                # newer than all odometry: applied once odometry catches up
    TOO_OLD = "too_old"          # before the odometry history: cannot be placed
    OUT_OF_ORDER = "out_of_order"  # older than the correction in use


class State(enum.Enum):
    ODOMETRY = "odometry"        # no map pose yet, odometry taken as the map pose
    LOCALISED = "localised"
    NOT_LOCALISED = "not_localised"  # no map pose yet (before_first_pose: stop)
    STALE = "stale"              # correction older than max_correction_age_s


class MapLocaliser:
    """The map pose of one robot from its odometry and a map-frame pose (module docstring)."""

    def __init__(self, params: LocalisationParams | None = None) -> None:
        self.params = params or LocalisationParams()
        self.history: deque[tuple[float, np.ndarray]] = deque()
        self.correction: np.ndarray | None = None   # T_map_odom
        self.correction_time = -math.inf             # stamp of the map pose it came from
        self.held: tuple[float, np.ndarray] | None = None
        self.dropped = 0                             # map poses that could not be used

    # ------------------------------------------------------------------ inputs
    def add_odom(self, t: float, pose: np.ndarray) -> bool:
        """Record odometry ``pose`` (odom frame) stamped ``t``; False if not newer than the
        last one (a re-sent or out-of-order message: not recorded). ValueError if not finite."""
        p = _finite_pose(pose, "odometry pose")
        t = _finite_time(t)
        if self.history and t <= self.history[-1][0] + STAMP_EPS:
            return False
        self.history.append((t, p))
        while len(self.history) > 2 and self.history[1][0] < t - self.params.history_s:
            self.history.popleft()
        if self.held is not None and t >= self.held[0] - STAMP_EPS:
            held, self.held = self.held, None
            self.add_map_pose(*held)
        return True

    def add_map_pose(self, t: float, pose: np.ndarray) -> Fix:
        """A map pose (``T_map_base``) stamped ``t``: becomes the correction if odometry can be
        placed at ``t`` (see :class:`Fix`). ValueError if not finite."""
        p = _finite_pose(pose, "map pose")
        t = _finite_time(t)
        if t < self.correction_time - STAMP_EPS:
            self.dropped += 1
            return Fix.OUT_OF_ORDER
        if not self.history or t > self.history[-1][0] + STAMP_EPS:
            if self.held is None or t >= self.held[0]:
                self.held = (t, p)
            return Fix.HELD
        odom = self.odom_at(t)
        if odom is None:
            self.dropped += 1
            return Fix.TOO_OLD
        self.correction = compose(p, inverse(odom))
        self.correction_time = t
        return Fix.APPLIED

    def odom_at(self, t: float) -> np.ndarray | None:
        """Odometry interpolated at ``t``; None outside the history."""
        h = self.history
        if not h or t < h[0][0] - STAMP_EPS or t > h[-1][0] + STAMP_EPS:
            return None
        if t >= h[-1][0]:
            return h[-1][1].copy()
        if t <= h[0][0]:
            return h[0][1].copy()
        times = [s for s, _ in h]
        k = int(np.searchsorted(times, t))     # times[k-1] < t <= times[k]
        (t0, p0), (t1, p1) = h[k - 1], h[k]
        return interpolate(p0, p1, (t - t0) / (t1 - t0))

    # ------------------------------------------------------------------ output
    def state(self, t: float) -> State:
        """Whether odometry stamped ``t`` can be given a map pose (and how)."""
        if self.correction is None:
            return State.ODOMETRY if self.params.before_first_pose == "odom" \
                else State.NOT_LOCALISED
        age = self.params.max_correction_age_s
        if age > 0 and t - self.correction_time > age + STAMP_EPS:
            return State.STALE
        return State.LOCALISED

    def to_map(self, t: float, odom_pose: np.ndarray) -> np.ndarray | None:
        """The map pose of odometry pose ``odom_pose`` stamped ``t``; None when the robot is
        not localised (it must stop)."""
        p = _finite_pose(odom_pose, "odometry pose")
        s = self.state(float(t))
        if s is State.ODOMETRY:
            return p
        if s is not State.LOCALISED:
            return None
        assert self.correction is not None
        return compose(self.correction, p)


def _finite_pose(pose: np.ndarray, what: str) -> np.ndarray:
    p = np.array(pose, dtype=float).reshape(3)
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{what} {p.tolist()}: must be finite (x, y, yaw)")
    p[2] = float(wrap_angle(p[2]))
    return p


def _finite_time(t: float) -> float:
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"stamp {t}: must be finite")
    return t

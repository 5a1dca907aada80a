"""What the simulator offers to test localisation: drifting odometry and an AMCL-like map pose.

Odometry drift is modelled as wheel odometry drifts: each step's true motion, taken in the
body frame, is reported with a scale error (wheel radius) and a curvature bias (wheel
separation, rad per metre driven), both seeded random walks over the distance driven. A robot
standing still therefore does not drift, and the odom frame starts at the map pose (as the
simulator's odometry always has). The map pose is a noisy measurement of the true pose,
``rate_hz`` times a second, stamped when it was measured and published ``latency_s`` later,
as AMCL's ``amcl_pose`` comes after the scan it was computed from. Both are off by default
(``config/sim.yaml``: ``odom_drift``, ``amcl_pose``), and then nothing here draws a random
number, so the episodes are unchanged.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields

import numpy as np
from giant_common.localisation import compose, inverse

from giant_common.config import (
    FINITE_NON_NEGATIVE,
    FINITE_POSITIVE,
    Checked,
    config_dir,
    flatten,
    from_params,
    load,
    param,
)


@dataclass(frozen=True)
class OdomDriftParams(Checked):
    """``odom_drift.*``: the random walks of the odometry's scale and curvature errors."""

    enabled: bool = param(False)
    scale_sigma: float = param(0.02, check=FINITE_NON_NEGATIVE,
                               note="initial scale error, a fraction, N(0, sigma)")
    scale_walk: float = param(0.005, check=FINITE_NON_NEGATIVE, note="per sqrt(m) driven")
    curvature_sigma: float = param(0.03, check=FINITE_NON_NEGATIVE,
                                   note="initial curvature bias, rad/m, N(0, sigma)")
    curvature_walk: float = param(0.02, check=FINITE_NON_NEGATIVE,
                                  note="rad/m per sqrt(m) driven")


@dataclass(frozen=True)
class AmclPoseParams(Checked):
    """``amcl_pose.*``: the simulated localiser's map pose."""

    enabled: bool = param(False)
    rate_hz: float = param(5.0, check=FINITE_POSITIVE)
    latency_s: float = param(0.2, check=FINITE_NON_NEGATIVE,
                             note="published this long after its stamp")
    position_sigma_m: float = param(0.03, check=FINITE_NON_NEGATIVE)
    yaw_sigma_rad: float = param(0.02, check=FINITE_NON_NEGATIVE)


@dataclass(frozen=True)
class SimLocalisationParams:
    """sim.yaml's ``odom_drift`` and ``amcl_pose`` sections."""

    odom_drift: OdomDriftParams = param(OdomDriftParams())
    amcl_pose: AmclPoseParams = param(AmclPoseParams())


SECTIONS = tuple(f.name for f in fields(SimLocalisationParams))   # sim.yaml's own sections


def sim_localisation_params(values: dict | None = None, source: str = "sim_node parameters"
                            ) -> SimLocalisationParams:
    """From sim.yaml's ``sim_node`` block, or from ``values`` (nested or ROS-dotted names;
    names of other sections are ignored)."""
    if values is None:
        path = config_dir() / "sim.yaml"
        return load(SimLocalisationParams, path, "sim_node", unknown="ignore")
    own = {k: v for k, v in flatten(values).items() if k.split(".", 1)[0] in SECTIONS}
    return from_params(SimLocalisationParams, own, source)


@dataclass
class MapFix:
    """One simulated localiser message: robot index, stamp, pose and its variances."""

    robot: int
    stamp: float
    pose: np.ndarray
    var_xy: float
    var_yaw: float


class SimLocalisation:
    """Per-robot drifting odometry and the AMCL-like map pose of one simulated world."""

    def __init__(self, params: SimLocalisationParams, start_poses: np.ndarray, seed: int
                 ) -> None:
        self.p = params
        poses = np.asarray(start_poses, dtype=float)
        n = len(poses)
        self.truth = poses.copy()          # true poses at the last update
        self.odom = poses.copy()           # drifted odometry (odom frame = map frame at t = 0)
        d = params.odom_drift
        # Own random streams: switching drift or the localiser on does not change the noise.
        self.drift_rng = np.random.default_rng((seed, 2))
        self.fix_rng = np.random.default_rng((seed, 3))
        self.scale = np.zeros(n)
        self.curvature = np.zeros(n)
        if d.enabled:
            self.scale = d.scale_sigma * self.drift_rng.standard_normal(n)
            self.curvature = d.curvature_sigma * self.drift_rng.standard_normal(n)
        self.next_fix = 0.0
        self.queue: deque[tuple[float, MapFix]] = deque()   # (publish time, fix)

    def advance(self, true_poses: np.ndarray) -> None:
        """The world stepped to ``true_poses``: integrate the odometry's view of the motion."""
        new = np.asarray(true_poses, dtype=float)
        if not self.p.odom_drift.enabled:
            self.truth, self.odom = new.copy(), new.copy()
            return
        d = self.p.odom_drift
        delta = compose(inverse(self.truth), new)              # body-frame motion (N, 3)
        dist = np.hypot(delta[:, 0], delta[:, 1])
        reported = delta.copy()
        reported[:, :2] *= (1.0 + self.scale)[:, None]
        reported[:, 2] += self.curvature * dist
        self.odom = compose(self.odom, reported)
        root = np.sqrt(dist)
        n = len(dist)
        self.scale = self.scale + d.scale_walk * root * self.drift_rng.standard_normal(n)
        self.curvature = self.curvature + d.curvature_walk * root * \
            self.drift_rng.standard_normal(n)
        self.truth = new.copy()

    def odometry(self, observed: np.ndarray) -> np.ndarray:
        """The published odometry poses: drifted, with the observation noise of ``observed``
        (the world's noisy reading of the true poses) on top."""
        out = np.asarray(observed, dtype=float).copy()
        out[:, :2] += self.odom[:, :2] - self.truth[:, :2]
        out[:, 2] = self.odom[:, 2] + (out[:, 2] - self.truth[:, 2])
        return out

    def velocity_scale(self) -> np.ndarray:
        """(N,) factor of the reported forward speed (the wheel-radius error)."""
        return 1.0 + self.scale

    def fixes(self, t: float, active: np.ndarray) -> list[MapFix]:
        """The map poses due for publication at sim time ``t`` (measure, then release the
        ones whose latency has passed). Call once per published step."""
        a = self.p.amcl_pose
        if not a.enabled:
            return []
        if t >= self.next_fix - 1e-9:
            self.next_fix = t + 1.0 / a.rate_hz
            n = len(self.truth)
            noise = self.fix_rng.standard_normal((n, 3)) * np.array(
                [a.position_sigma_m, a.position_sigma_m, a.yaw_sigma_rad])
            for i in np.flatnonzero(active):
                pose = self.truth[i] + noise[i]
                self.queue.append((t + a.latency_s, MapFix(int(i), t, pose,
                                                           a.position_sigma_m ** 2,
                                                           a.yaw_sigma_rad ** 2)))
        out = []
        while self.queue and self.queue[0][0] <= t + 1e-9:
            out.append(self.queue.popleft()[1])
        return out

"""The robot's own pose for the tracker: odometry pose fused with odometry twist.

Tracked positions are ``ego pose (+) relative return``, so every centimetre of ego-pose
error shows up in the tracks, and pose error that changes from scan to scan shows up as
false velocity. A real odometry pose is smooth (integrated wheel ticks; it drifts, but
slowly); the simulator's evaluation noise, however, is i.i.d. +-0.1 m per step. An EKF
whose motion model integrates the odometry twist (v, w) and whose measurement is the
odometry pose removes that jitter -- with the simulator's figures the pose error drops from
0.058 m to about 0.02 m, and more importantly changes slowly -- while on a real, smooth
odometry it simply follows the pose. A pose innovation larger than ``jump_m`` / ``jump_rad``
or a pause longer than ``max_gap_s`` is an odometry reset or teleport: the filter restarts
and reports it, so that the tracker clears its tracks instead of producing absurd speeds.
"""

from __future__ import annotations

import math

import numpy as np

from giant_tracker.params import EgoParams, SensorModel


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class EgoFilter:
    """EKF over (x, y, heading) with the unicycle model driven by the measured twist."""

    def __init__(self, p: EgoParams, sensor: SensorModel) -> None:
        self.p = p
        # Uniform noise of half-width a has standard deviation a / sqrt(3).
        self.sigma_pos = max(sensor.position_m / math.sqrt(3.0), 1e-3)
        self.sigma_vel = max(sensor.velocity_mps / math.sqrt(3.0), 1e-3)
        self.sigma_heading = max(p.heading_sigma_rad, 1e-4)
        # The odometry pose's covariance and the twist's, fixed by the parameters.
        self._R = np.diag([self.sigma_pos ** 2, self.sigma_pos ** 2, self.sigma_heading ** 2])
        self._V = np.diag([self.sigma_vel ** 2, self.sigma_vel ** 2])
        self.reset()

    def reset(self) -> None:
        """Forget the pose; the next update starts from the measurement."""
        self.x: np.ndarray | None = None
        self.P = np.zeros((3, 3))
        self.t: float | None = None
        self.velocity = np.zeros(2)  # world-frame velocity of the robot (m/s)

    def _start(self, t: float, z: np.ndarray) -> None:
        self.x = z.copy()
        self.P = self._R.copy()
        self.t = t

    def update(self, t: float, pose: np.ndarray, twist: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, str]:
        """Fuse the odometry at time ``t``.

        Returns (pose estimate (3,), its covariance (3, 3), reset reason or "").
        """
        z = np.asarray(pose, dtype=float).copy()
        z[2] = wrap(z[2])
        if self.x is None or self.t is None:
            self._start(t, z)
            self._set_velocity(twist)
            return self.x.copy(), self.P.copy(), ""
        dt = t - self.t
        if dt < 0.0 or dt > self.p.max_gap_s:
            why = f"time jumped by {dt:+.2f} s (max gap {self.p.max_gap_s} s)"
            self._start(t, z)
            self._set_velocity(twist)
            return self.x.copy(), self.P.copy(), why
        v, w = (float(twist[0]), float(twist[1])) if twist is not None else (0.0, 0.0)
        th = self.x[2] + 0.5 * w * dt
        c, s = math.cos(th), math.sin(th)
        xp = self.x + np.array([v * dt * c, v * dt * s, w * dt])
        F = np.array([[1.0, 0.0, -v * dt * s], [0.0, 1.0, v * dt * c], [0.0, 0.0, 1.0]])
        G = np.array([[dt * c, 0.0], [dt * s, 0.0], [0.0, dt]])
        # No twist: fall back to trusting the pose.
        Q = self._R * 4.0 if twist is None else G @ self._V @ G.T
        with np.errstate(over="ignore", invalid="ignore"):   # an absurd twist: checked below
            Pp = F @ self.P @ F.T + Q
        if not (np.isfinite(Pp).all() and np.isfinite(xp).all()):
            why = (f"odometry twist (v {v:.3g} m/s, w {w:.3g} rad/s) over {dt:.3g} s gives a "
                   "non-finite prediction")
            self._start(t, z)
            self._set_velocity(None)
            return self.x.copy(), self.P.copy(), why
        nu = z - xp
        nu[2] = wrap(nu[2])
        if math.hypot(nu[0], nu[1]) > self.p.jump_m or abs(nu[2]) > self.p.jump_rad:
            why = (f"odometry jumped by {math.hypot(nu[0], nu[1]):.2f} m / {nu[2]:+.2f} rad "
                   f"(limits {self.p.jump_m} m, {self.p.jump_rad} rad)")
            self._start(t, z)
            self._set_velocity(twist)
            return self.x.copy(), self.P.copy(), why
        self.t = t
        if not self.p.filter:
            self.x = z
            self.P = self._R.copy()
        else:
            R = self._R
            S = Pp + R
            K = Pp @ np.linalg.inv(S)
            self.x = xp + K @ nu
            self.x[2] = wrap(self.x[2])
            ikh = np.eye(3) - K
            self.P = ikh @ Pp @ ikh.T + K @ R @ K.T
        self._set_velocity(twist)
        return self.x.copy(), self.P.copy(), ""

    def _set_velocity(self, twist: np.ndarray | None) -> None:
        v = float(twist[0]) if twist is not None else 0.0
        th = float(self.x[2]) if self.x is not None else 0.0
        self.velocity = np.array([v * math.cos(th), v * math.sin(th)])

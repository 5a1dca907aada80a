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
from giant_tracker.vec import columns

_EYE3 = np.eye(3)


def wrap(a: float | np.ndarray) -> float | np.ndarray:
    """Angle(s) wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class EgoBatch:
    """The EKF of :class:`EgoFilter` for N robots at once, one row per robot.

    The trackers of a whole fleet step together (:class:`giant_tracker.batch.TrackerBatch`):
    each robot's filter is independent, so every robot follows exactly the single-robot
    equations, but a step costs a fixed number of array operations instead of a dozen per
    robot.
    """

    def __init__(self, p: EgoParams, sensor: SensorModel, n: int) -> None:
        self.p = p
        # Uniform noise of half-width a has standard deviation a / sqrt(3).
        self.sigma_pos = max(sensor.position_m / math.sqrt(3.0), 1e-3)
        self.sigma_vel = max(sensor.velocity_mps / math.sqrt(3.0), 1e-3)
        self.sigma_heading = max(p.heading_sigma_rad, 1e-4)
        # The odometry pose's covariance and the twist's, fixed by the parameters.
        self._R = np.diag([self.sigma_pos ** 2, self.sigma_pos ** 2, self.sigma_heading ** 2])
        self._V = np.diag([self.sigma_vel ** 2, self.sigma_vel ** 2])
        self.n = n
        self.x = np.zeros((n, 3))
        self.P = np.zeros((n, 3, 3))
        self.t = np.full(n, math.nan)        # NaN: not started (the next update starts it)
        self.velocity = np.zeros((n, 2))     # world-frame velocity of each robot (m/s)

    def reset(self, rows: np.ndarray | slice = slice(None)) -> None:
        """Forget the poses of ``rows``; their next update starts from the measurement."""
        self.x[rows] = 0.0
        self.P[rows] = 0.0
        self.t[rows] = math.nan
        self.velocity[rows] = 0.0

    def started(self, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        return ~np.isnan(self.t[rows])

    def update(self, rows: np.ndarray, t: float, pose: np.ndarray, twist: np.ndarray,
               has_twist: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Fuse the odometry of robots ``rows`` (R,) at time ``t``: poses (R, 3), twists
        (R, 2) where ``has_twist`` (R,) (elsewhere ignored: the pose alone is trusted).

        Returns (pose estimates (R, 3), their covariances (R, 3, 3), reset reason or "" per
        robot).
        """
        n = len(rows)
        z = np.array(pose, dtype=float).reshape(n, 3)
        z[:, 2] = wrap(z[:, 2])
        all_twist = bool(has_twist.all())
        tw = np.asarray(twist, dtype=float) if all_twist else np.where(has_twist[:, None],
                                                                        twist, 0.0)
        why = [""] * n
        dt = t - self.t[rows]
        fresh = np.isnan(dt)
        jumped = ~fresh & ((dt < 0.0) | (dt > self.p.max_gap_s))
        for k in jumped.nonzero()[0].tolist():
            why[k] = f"time jumped by {dt[k]:+.2f} s (max gap {self.p.max_gap_s} s)"
        start = fresh | jumped
        run = (~start).nonzero()[0]
        # Every robot running (none starting or restarting) is the usual step: the selections
        # below are then skipped (the same numbers, fewer array operations).
        every = len(run) == n
        keep_twist = has_twist.copy()
        if len(run):
            r = rows if every else rows[run]
            x = self.x[r]
            d, v, w = (dt, tw[:, 0], tw[:, 1]) if every else (dt[run], tw[run, 0], tw[run, 1])
            th = x[:, 2] + 0.5 * w * d
            c, s = np.cos(th), np.sin(th)
            vd = v * d
            vdc, vds = vd * c, vd * s
            xp = np.empty_like(x)
            xp[:, 0] = x[:, 0] + vdc
            xp[:, 1] = x[:, 1] + vds
            xp[:, 2] = x[:, 2] + w * d
            k = len(run)
            F = _EYE3[None].repeat(k, axis=0)
            F[:, 0, 2], F[:, 1, 2] = -vds, vdc
            G = np.zeros((k, 3, 2))
            G[:, 0, 0], G[:, 1, 0], G[:, 2, 1] = d * c, d * s, d
            # An absurd twist gives non-finite rows: they are restarted below.
            with np.errstate(over="ignore", invalid="ignore"):
                Q = G @ self._V @ G.transpose(0, 2, 1)
                if not all_twist:  # no twist: fall back to trusting the pose
                    Q = np.where(has_twist[run, None, None], Q, self._R * 4.0)
                Pp = F @ self.P[r] @ F.transpose(0, 2, 1) + Q
                finite = np.isfinite(Pp).all(axis=(1, 2)) & np.isfinite(xp).all(axis=1)
                nu = (z if every else z[run]) - xp
                nu[:, 2] = wrap(nu[:, 2])
                step = np.hypot(nu[:, 0], nu[:, 1])
                leap = finite & ((step > self.p.jump_m) | (np.abs(nu[:, 2]) > self.p.jump_rad))
            ok = finite & ~leap
            if not ok.all():
                for j in (~finite).nonzero()[0].tolist():
                    why[run[j]] = (f"odometry twist (v {v[j]:.3g} m/s, w {w[j]:.3g} rad/s) "
                                   f"over {d[j]:.3g} s gives a non-finite prediction")
                    keep_twist[run[j]] = False
                for j in leap.nonzero()[0].tolist():
                    why[run[j]] = (f"odometry jumped by {step[j]:.2f} m / {nu[j, 2]:+.2f} rad "
                                   f"(limits {self.p.jump_m} m, {self.p.jump_rad} rad)")
                start[run] = ~ok
                run, r, xp, Pp, nu = run[ok], r[ok], xp[ok], Pp[ok], nu[ok]
            self.t[r] = t
            if not self.p.filter:
                self.x[r] = z[run]
                self.P[r] = self._R
            elif len(run):
                R = self._R
                K = Pp @ np.linalg.inv(Pp + R)
                xn = xp + (K @ nu[:, :, None])[:, :, 0]
                xn[:, 2] = wrap(xn[:, 2])
                self.x[r] = xn
                ikh = _EYE3 - K
                self.P[r] = ikh @ Pp @ ikh.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
        if start.any():
            rs = rows[start]
            self.x[rs] = z[start]
            self.P[rs] = self._R
            self.t[rs] = t
        v = tw[:, 0] if keep_twist.all() else np.where(keep_twist, tw[:, 0], 0.0)
        th = self.x[rows, 2]
        self.velocity[rows] = columns(v * np.cos(th), v * np.sin(th))
        return self.x[rows], self.P[rows], why


class EgoFilter:
    """EKF over (x, y, heading) with the unicycle model driven by the measured twist: one
    robot's row of an :class:`EgoBatch` (its own, or that of a fleet's batch)."""

    def __init__(self, p: EgoParams, sensor: SensorModel, batch: EgoBatch | None = None,
                 row: int = 0) -> None:
        self.batch = batch if batch is not None else EgoBatch(p, sensor, 1)
        self.row = np.array([row])
        self.p = p

    def reset(self) -> None:
        """Forget the pose; the next update starts from the measurement."""
        self.batch.reset(self.row)

    @property
    def x(self) -> np.ndarray | None:
        return self.batch.x[self.row[0]].copy() if self.batch.started(self.row)[0] else None

    @property
    def P(self) -> np.ndarray:  # noqa: N802 (the EKF covariance's usual name)
        return self.batch.P[self.row[0]].copy()

    @property
    def t(self) -> float | None:
        t = float(self.batch.t[self.row[0]])
        return None if math.isnan(t) else t

    @property
    def velocity(self) -> np.ndarray:
        """World-frame velocity of the robot (m/s)."""
        return self.batch.velocity[self.row[0]].copy()

    def update(self, t: float, pose: np.ndarray, twist: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, str]:
        """Fuse the odometry at time ``t``.

        Returns (pose estimate (3,), its covariance (3, 3), reset reason or "").
        """
        has = np.array([twist is not None])
        tw = np.zeros((1, 2)) if twist is None else np.asarray(twist, dtype=float).reshape(1, 2)
        x, P, why = self.batch.update(self.row, t, np.asarray(pose, dtype=float)[None], tw, has)
        return x[0], P[0], why[0]

"""Differential-drive (unicycle) kinematics, exact for a constant command over a step.

The simulator and the batched trainer both move robots with ``integrate``, so their motion is
identical to floating-point rounding. Using the closed-form arc (not Euler) keeps a robot that
turns while driving on the circle it should follow, whatever the substep count.
"""

from __future__ import annotations

import numpy as np

from giant_common.robot import RobotParams


def clamp_commands(cmds: np.ndarray, robot: RobotParams) -> np.ndarray:
    """Clamp (…, 2) (v, w) commands to the robot's limits; NaN/inf must be filtered before."""
    c = np.asarray(cmds, dtype=float)
    v = np.clip(c[..., 0], robot.v_min, robot.v_max)
    w = np.clip(c[..., 1], -robot.w_max, robot.w_max)
    return np.stack([v, w], axis=-1)


def integrate(poses: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """Poses (…, 3) after driving at constant (v, w) for ``dt`` seconds (closed-form arc).

    Uses the chord form  d = v*dt*sinc(w*dt/2)  along the mean heading, which is exact and
    numerically stable as w -> 0.
    """
    x, y, th = poses[..., 0], poses[..., 1], poses[..., 2]
    half = 0.5 * w * dt
    chord = v * dt * np.sinc(half / np.pi)
    mid = th + half
    out = np.empty(np.broadcast(x, v).shape + (3,))
    out[..., 0] = x + chord * np.cos(mid)
    out[..., 1] = y + chord * np.sin(mid)
    out[..., 2] = wrap_angle(th + w * dt)
    return out


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def world_velocity(poses: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Linear velocity (…, 2) in the world frame of robots driving at speed v."""
    return np.stack([v * np.cos(poses[..., 2]), v * np.sin(poses[..., 2])], axis=-1)

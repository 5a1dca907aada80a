"""Checks of incoming data that the controller and the node share (plain Python, no rclpy).

Each check raises ``ValueError`` with a message that starts with the message field at fault
(``ranges``, ``angle_max``, ``header.frame_id``, ...) and says what is accepted, so the
node's throttled warning tells an integrator exactly what to fix; the robot concerned is
stopped until a good message arrives.
"""

from __future__ import annotations

import math

import numpy as np


def check_beam_count(n: int, angle_min: float, angle_increment: float,
                     angle_max: float | None) -> None:
    """``angle_max`` must agree with the beam count, as sensor_msgs/LaserScan defines it.

    A driver that sends 60 beams with the increment of 120 would otherwise be read as a
    180-degree scanner and the policy would believe the back half of the world is empty.
    """
    if n * abs(angle_increment) > 2.0 * math.pi + 0.5 * abs(angle_increment):
        raise ValueError(f"angle_increment: {n} beams x {angle_increment} rad exceed a full "
                         "circle; accepted: beams * |angle_increment| <= 2*pi")
    if angle_max is None:
        return
    if not math.isfinite(angle_max):
        raise ValueError(f"angle_max must be finite, got {angle_max}")
    expected = angle_min + (n - 1) * angle_increment
    if not abs(angle_max - expected) <= 0.5 * abs(angle_increment) + 1e-6:
        raise ValueError(f"ranges: {n} beams from angle_min {angle_min:.4f} by "
                         f"{angle_increment:.5f} rad end at {expected:.4f}, but angle_max is "
                         f"{angle_max:.4f}")


def check_nan_fraction(ranges: np.ndarray, max_fraction: float) -> None:
    """REP 117 NaN means an erroneous reading; a scan that is mostly NaN is a blind sensor.

    Reading it as "no return" would show the policy open space everywhere.
    """
    if max_fraction >= 1.0 or ranges.size == 0:
        return
    share = float(np.count_nonzero(np.isnan(ranges))) / ranges.size
    if share > max_fraction:
        raise ValueError(f"ranges: {100 * share:.0f} % of the beams are NaN (erroneous); at most "
                         f"{100 * max_fraction:.0f} % accepted (max_nan_fraction)")


def check_quaternion(field: str, x: float, y: float, z: float, w: float) -> None:
    """A quaternion with a non-finite or zero component set is no rotation at all (its yaw
    formula would still return a number)."""
    q = (x, y, z, w)
    if not all(math.isfinite(c) for c in q) or sum(c * c for c in q) < 1e-6:
        raise ValueError(f"{field} = {q}: must be a finite, non-zero quaternion")


def check_frame(field: str, frame: str, expected: str) -> None:
    """A message in another frame would be read in the wrong coordinates (no tf2 here)."""
    if frame != expected:
        raise ValueError(f"{field} = {frame!r}: must be {expected!r}")

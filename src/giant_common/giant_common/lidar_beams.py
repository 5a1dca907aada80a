"""Beam layout of a 2-D LiDAR, shared by the simulated scans, the ROS LaserScan and the
observation.

A full circle uses angle_min = -pi and increment 2*pi/beams (beam ``beams//2`` points
straight ahead); a partial field of view is centred on the heading, angle_min = -fov/2,
increment fov/(beams-1).
"""

from __future__ import annotations

import math

import numpy as np

from giant_common.robot import LidarParams

TWO_PI = 2.0 * math.pi


def beam_layout(spec: LidarParams) -> tuple[float, float, bool]:
    """(angle_min, angle_increment, full_circle) of a LiDAR spec."""
    fov = math.radians(spec.fov_deg)
    if spec.fov_deg >= 360.0 - 1e-9:
        return -math.pi, TWO_PI / spec.beams, True
    if spec.beams < 2:
        raise ValueError("a LiDAR with a partial field of view needs >= 2 beams")
    return -0.5 * fov, fov / (spec.beams - 1), False


def beam_angles(spec: LidarParams) -> np.ndarray:
    """Beam angles relative to the robot heading, (beams,)."""
    a0, inc, _ = beam_layout(spec)
    return a0 + inc * np.arange(spec.beams)

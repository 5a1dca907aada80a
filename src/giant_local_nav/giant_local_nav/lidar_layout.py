"""The simulator's LaserScan geometry as the node would receive it (angle_min, increment,
range_min, range_max), so in-process users feed ``LocalNavigator`` exactly what the
sim_node publishes."""

from __future__ import annotations

from giant_common.lidar_beams import beam_layout
from giant_common.robot import LidarParams


def sim_scan_geometry(spec: LidarParams) -> tuple[float, float, float, float]:
    a0, inc, _ = beam_layout(spec)
    return a0, inc, spec.range_min, spec.range_max

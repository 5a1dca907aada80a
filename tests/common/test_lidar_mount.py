"""The LiDAR mount: exact returns in base_link, and scans re-binned about the robot's centre,
against geometry (a wall at a known distance) and the simulator's exact raycaster."""

from __future__ import annotations

import math

import numpy as np
import pytest
from giant_common.lidar_beams import beam_layout
from giant_common.lidar_mount import LidarMount, recentre_scan, scan_points, sensor_poses
from giant_common.robot import LidarParams

from giant_sim import lidar

SPEC = LidarParams(120, 360.0, 3.5)
A0, INC, _ = beam_layout(SPEC)
LAYOUT = (A0, INC, SPEC.beams)
ANG = A0 + INC * np.arange(SPEC.beams)
TB3 = LidarMount(-0.032, 0.0, 0.0)            # TurtleBot3 base_scan


def wall_ranges_from(sensor: np.ndarray, wall_x: float, rmax: float) -> np.ndarray:
    """A sensor at (x, y, yaw) in front of the wall x = wall_x: t = (wall_x - x) / cos(a)."""
    a = sensor[2] + ANG
    with np.errstate(divide="ignore"):
        t = (wall_x - sensor[0]) / np.cos(a)
    return np.where((np.cos(a) > 1e-9) & (t < rmax), t, np.inf)


@pytest.mark.parametrize("mount", [TB3, LidarMount(0.1, -0.05, 0.4), LidarMount(0.0, 0.0, 0.2)])
def test_wall_seen_from_a_mounted_sensor_reads_as_from_the_centre(mount):
    ranges = wall_ranges_from(mount.pose, 2.0, SPEC.range_max)
    out = recentre_scan(ranges, A0, INC, 0.0, SPEC.range_max, mount, LAYOUT)
    expected = wall_ranges_from(np.zeros(3), 2.0, SPEC.range_max)
    # straight ahead the centre is exactly 2 m from the wall
    assert out[SPEC.beams // 2] == pytest.approx(2.0, abs=1e-9)
    # a flat wall is exact, except where the sensor's view ends at its range_max first
    inner = expected < SPEC.range_max - 0.3
    assert np.allclose(out[inner], expected[inner], atol=1e-9)
    assert np.all(np.isinf(out[np.isinf(expected)]))


def test_scan_points_are_the_returns_in_base_link():
    mount = LidarMount(-0.032, 0.1, math.pi / 2)
    r = np.full(SPEC.beams, np.inf)
    r[SPEC.beams // 2] = 1.0                      # straight ahead of the sensor, which faces +y
    p = scan_points(r, A0, INC, mount)[SPEC.beams // 2]
    assert np.allclose(p, [-0.032, 1.1], atol=1e-12)


def test_centred_mount_is_the_identity_and_a_whole_beam_yaw_a_roll():
    r = np.linspace(0.5, 3.0, SPEC.beams)
    assert np.array_equal(recentre_scan(r, A0, INC, 0.0, 3.5, LidarMount(), LAYOUT), r)
    rolled = recentre_scan(r, A0, INC, 0.0, 3.5, LidarMount(0.0, 0.0, 2 * INC), LAYOUT)
    assert np.array_equal(rolled, np.roll(r, 2))


def test_matches_the_simulators_raycast_from_the_centre_in_a_room():
    """A room with a round obstacle: walls are exact, the disc (a chord between beams) is
    within a centimetre or two."""
    segs = np.array([[-2.0, -1.5, 2.5, -1.5], [2.5, -1.5, 2.5, 1.8], [2.5, 1.8, -2.0, 1.8],
                     [-2.0, 1.8, -2.0, -1.5]])
    discs = np.array([[1.0, 0.6, 0.25]])
    robot = np.array([0.2, -0.1, 0.7])
    mount = LidarMount(-0.08, 0.03, 0.1)
    sensor = sensor_poses(robot, mount)
    seen = lidar.scan(sensor[None, None], SPEC, discs=discs[None], segments=segs[None])[0, 0]
    seen = np.where(seen >= SPEC.range_max, np.inf, seen)
    out = recentre_scan(seen, A0, INC, 0.0, SPEC.range_max, mount, LAYOUT)
    truth = lidar.scan(robot[None, None], SPEC, discs=discs[None], segments=segs[None])[0, 0]
    truth = np.where(truth >= SPEC.range_max, np.inf, truth)
    both = np.isfinite(out) & np.isfinite(truth)
    assert both.sum() >= 110
    err = np.abs(out[both] - truth[both])
    assert np.median(err) < 1e-6                  # most beams hit a wall: exact
    # the disc is approximated by chords, corners are cut by one; at the disc's silhouette
    # the centre and the sensor see past it differently (one or two beams)
    assert np.mean(err < 0.05) >= 0.97


def test_nan_beams_stay_erroneous_and_far_returns_become_no_return():
    r = wall_ranges_from(TB3.pose, 2.0, SPEC.range_max)
    r[:30] = np.nan                                # the sensor's rear quarter is broken
    out = recentre_scan(r, A0, INC, 0.0, SPEC.range_max, TB3, LAYOUT)
    assert np.isnan(out[:25]).all() and not np.isnan(out[45:75]).any()
    far = np.full(SPEC.beams, 3.4)                 # a circle 3.4 m around a sensor 0.3 m back:
    out = recentre_scan(far, A0, INC, 0.0, SPEC.range_max, LidarMount(-0.3, 0.0, 0.0), LAYOUT)
    assert out[SPEC.beams // 2] == pytest.approx(3.1, abs=1e-9)    # 3.1 m ahead of the centre
    assert np.isinf(out[0])                        # 3.7 m behind it: beyond range_max

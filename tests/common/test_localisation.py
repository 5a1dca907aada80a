"""MapLocaliser: the map -> odom correction against hand-computed transform chains."""

from __future__ import annotations

import math

import numpy as np
import pytest
from giant_common.localisation import (
    Fix,
    LocalisationParams,
    MapLocaliser,
    State,
    compose,
    interpolate,
    inverse,
)

from giant_common.config import ConfigError

TOL = 1e-9


def test_compose_and_inverse_by_hand():
    a = np.array([3.0, 4.0, math.pi / 2])
    b = np.array([1.0, 0.0, 0.0])
    # 1 m ahead of a robot at (3, 4) facing +y is (3, 5)
    assert np.allclose(compose(a, b), [3.0, 5.0, math.pi / 2], atol=TOL)
    # the inverse of "rotate by 90 deg, then move to (3, 4)" brings (3, 4) back to the origin
    assert np.allclose(inverse(a), [-4.0, 3.0, -math.pi / 2], atol=TOL)
    assert np.allclose(compose(a, inverse(a)), 0.0, atol=TOL)


def test_interpolate_takes_the_short_way_round():
    p = interpolate(np.array([0.0, 0.0, 3.0]), np.array([2.0, 4.0, -3.0]), 0.5)
    assert np.allclose(p[:2], [1.0, 2.0], atol=TOL)
    assert abs(abs(p[2]) - math.pi) < 1e-9     # through +-pi, not through 0


def test_correction_at_an_odometry_stamp():
    loc = MapLocaliser(LocalisationParams(pose_topic="amcl_pose"))
    loc.add_odom(1.0, [1.0, 0.0, 0.0])
    # AMCL: at t = 1 the robot is at (3, 4) facing +y  ->  T_map_odom = (3, 3, pi/2) by hand
    assert loc.add_map_pose(1.0, [3.0, 4.0, math.pi / 2]) is Fix.APPLIED
    assert np.allclose(loc.correction, [3.0, 3.0, math.pi / 2], atol=TOL)
    loc.add_odom(2.0, [2.0, 0.0, 0.0])          # 1 m further along odom's x = map's +y
    assert np.allclose(loc.to_map(2.0, [2.0, 0.0, 0.0]), [3.0, 5.0, math.pi / 2], atol=TOL)
    assert loc.state(2.0) is State.LOCALISED


def test_late_map_pose_uses_odometry_interpolated_at_its_stamp():
    loc = MapLocaliser(LocalisationParams(pose_topic="amcl_pose"))
    loc.add_odom(0.0, [0.0, 0.0, 0.0])
    loc.add_odom(1.0, [1.0, 0.0, math.pi / 2])
    # stamped 0.5: odometry then was (0.5, 0, pi/4)
    assert loc.add_map_pose(0.5, [5.0, 5.0, 0.0]) is Fix.APPLIED
    # motion from (0.5, 0, pi/4) to (1, 0, pi/2) in the body frame: (0.5 cos45, -0.5 sin45),
    # a quarter turn of pi/4; seen from the map pose (5, 5, 0):
    h = 0.5 * math.sqrt(0.5)
    assert np.allclose(loc.to_map(1.0, [1.0, 0.0, math.pi / 2]), [5.0 + h, 5.0 - h, math.pi / 4],
                       atol=TOL)


def test_no_map_pose_yet_odometry_or_stop():
    odom = [1.0, 2.0, 0.3]
    as_odom = MapLocaliser(LocalisationParams(pose_topic="amcl_pose", before_first_pose="odom"))
    as_odom.add_odom(0.0, odom)
    assert np.allclose(as_odom.to_map(0.0, odom), odom) and as_odom.state(0.0) is State.ODOMETRY
    stop = MapLocaliser(LocalisationParams(pose_topic="amcl_pose", before_first_pose="stop"))
    stop.add_odom(0.0, odom)
    assert stop.to_map(0.0, odom) is None and stop.state(0.0) is State.NOT_LOCALISED


def test_stale_correction_stops_and_a_new_one_resumes():
    loc = MapLocaliser(LocalisationParams(pose_topic="amcl_pose", max_correction_age_s=1.0))
    loc.add_odom(0.0, [0.0, 0.0, 0.0])
    loc.add_map_pose(0.0, [1.0, 0.0, 0.0])
    loc.add_odom(0.9, [0.1, 0.0, 0.0])
    assert np.allclose(loc.to_map(0.9, [0.1, 0.0, 0.0]), [1.1, 0.0, 0.0], atol=TOL)
    loc.add_odom(1.5, [0.2, 0.0, 0.0])
    assert loc.state(1.5) is State.STALE and loc.to_map(1.5, [0.2, 0.0, 0.0]) is None
    assert loc.add_map_pose(1.5, [2.0, 0.0, 0.0]) is Fix.APPLIED
    assert np.allclose(loc.to_map(1.5, [0.2, 0.0, 0.0]), [2.0, 0.0, 0.0], atol=TOL)


def test_never_stale_by_default():
    loc = MapLocaliser(LocalisationParams(pose_topic="amcl_pose"))
    loc.add_odom(0.0, [0.0, 0.0, 0.0])
    loc.add_map_pose(0.0, [1.0, 0.0, 0.0])
    loc.add_odom(1000.0, [0.0, 0.0, 0.0])
    assert loc.state(1000.0) is State.LOCALISED


def test_out_of_order_and_too_old_map_poses_are_dropped():
    loc = MapLocaliser(LocalisationParams(pose_topic="amcl_pose", history_s=1.0))
    for k in range(31):                          # 3 s of odometry at 10 Hz, standing still
        loc.add_odom(0.1 * k, [0.0, 0.0, 0.0])
    assert loc.add_map_pose(2.5, [1.0, 0.0, 0.0]) is Fix.APPLIED
    assert loc.add_map_pose(2.2, [9.0, 0.0, 0.0]) is Fix.OUT_OF_ORDER
    assert np.allclose(loc.correction, [1.0, 0.0, 0.0], atol=TOL)
    fresh = MapLocaliser(LocalisationParams(pose_topic="amcl_pose", history_s=1.0))
    for k in range(31):
        fresh.add_odom(0.1 * k, [0.0, 0.0, 0.0])
    assert fresh.add_map_pose(0.5, [1.0, 0.0, 0.0]) is Fix.TOO_OLD   # before the 1 s kept
    assert fresh.correction is None and fresh.dropped == 1


def test_map_pose_ahead_of_odometry_is_held_until_odometry_reaches_it():
    loc = MapLocaliser(LocalisationParams(pose_topic="amcl_pose"))
    loc.add_odom(0.0, [0.0, 0.0, 0.0])
    assert loc.add_map_pose(0.1, [5.0, 0.0, 0.0]) is Fix.HELD
    assert loc.correction is None
    loc.add_odom(0.1, [1.0, 0.0, 0.0])
    assert np.allclose(loc.correction, [4.0, 0.0, 0.0], atol=TOL)


def test_odometry_out_of_order_is_not_recorded_and_nan_is_rejected():
    loc = MapLocaliser(LocalisationParams(pose_topic="amcl_pose"))
    assert loc.add_odom(1.0, [0.0, 0.0, 0.0])
    assert not loc.add_odom(1.0, [0.0, 0.0, 0.0])    # a re-send
    assert not loc.add_odom(0.5, [9.0, 0.0, 0.0])    # older
    assert len(loc.history) == 1
    with pytest.raises(ValueError, match="odometry pose"):
        loc.add_odom(2.0, [float("nan"), 0.0, 0.0])
    with pytest.raises(ValueError, match="map pose"):
        loc.add_map_pose(1.0, [0.0, float("inf"), 0.0])
    with pytest.raises(ValueError, match="stamp"):
        loc.add_map_pose(float("nan"), [0.0, 0.0, 0.0])


def test_bad_parameters_name_themselves():
    with pytest.raises(ConfigError, match="before_first_pose"):
        LocalisationParams(before_first_pose="guess")
    with pytest.raises(ConfigError, match="history_s"):
        LocalisationParams(history_s=0.0)
    with pytest.raises(ConfigError, match="max_correction_age_s"):
        LocalisationParams(max_correction_age_s=-1.0)

"""The simulator's means to test localisation: odometry drift, the AMCL-like map pose and a
LiDAR mounted off-centre."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_common.localisation import LocalisationParams, MapLocaliser
from giant_common.robot import shared_params
from giant_sim.localisation_sim import (
    AmclPoseParams,
    OdomDriftParams,
    SimLocalisation,
    SimLocalisationParams,
    sim_localisation_params,
)
from giant_sim.scenarios import Scenario
from giant_sim.world import World

from giant_common.config import ConfigError

DRIFT = SimLocalisationParams(odom_drift=OdomDriftParams(enabled=True, curvature_sigma=0.1))


def drive(sim: SimLocalisation, steps: int, v: float, w: float = 0.0, dt: float = 0.1
          ) -> np.ndarray:
    """Advance a unicycle at (v, w) from sim.truth; returns the true poses."""
    truth = sim.truth.copy()
    for _ in range(steps):
        truth[:, 2] += w * dt
        truth[:, 0] += v * dt * np.cos(truth[:, 2])
        truth[:, 1] += v * dt * np.sin(truth[:, 2])
        sim.advance(truth)
    return truth


def test_off_by_default_odometry_is_the_observation_and_no_fixes():
    p = sim_localisation_params()
    assert not p.odom_drift.enabled and not p.amcl_pose.enabled
    sim = SimLocalisation(p, np.zeros((3, 3)), seed=1)
    drive(sim, 20, 1.0, 0.3)
    obs = sim.truth + np.array([0.05, -0.02, 0.0])
    assert np.array_equal(sim.odometry(obs), obs)
    assert sim.fixes(2.0, np.ones(3, bool)) == []


def test_drift_grows_with_distance_and_not_standing_still():
    sim = SimLocalisation(DRIFT, np.zeros((4, 3)), seed=7)
    truth = drive(sim, 100, 1.0)                    # 10 m straight
    err = np.hypot(*(sim.odometry(truth) - truth)[:, :2].T)
    assert np.all(err > 0.05) and np.all(err < 10.0)
    before = sim.odometry(truth).copy()
    drive(sim, 50, 0.0)                             # standing still
    assert np.allclose(sim.odometry(sim.truth), before, atol=1e-12)
    again = SimLocalisation(DRIFT, np.zeros((4, 3)), seed=7)
    assert np.allclose(again.odometry(drive(again, 100, 1.0)), before, atol=1e-12)  # seeded


def test_amcl_fix_rate_latency_and_stamp():
    p = SimLocalisationParams(amcl_pose=AmclPoseParams(enabled=True, rate_hz=5.0,
                                                       latency_s=0.2, position_sigma_m=0.0,
                                                       yaw_sigma_rad=0.0))
    sim = SimLocalisation(p, np.zeros((1, 3)), seed=0)
    got, truth_at = [], {}
    for k in range(11):                             # t = 0.0 .. 1.0
        t = round(0.1 * k, 10)
        if k:
            drive(sim, 1, 1.0)
        truth_at[t] = sim.truth[0].copy()
        got += [(t, f) for f in sim.fixes(t, np.ones(1, bool))]
    # measured at 0, 0.2, ..., 0.8 and each published 0.2 s after its stamp
    assert [round(f.stamp, 6) for _, f in got] == [0.0, 0.2, 0.4, 0.6, 0.8]
    assert all(abs(t - f.stamp - 0.2) < 1e-9 for t, f in got)
    for _, f in got:                                # noise off: the true pose at the stamp
        assert np.allclose(f.pose, truth_at[round(f.stamp, 6)], atol=1e-12)


def test_localiser_recovers_the_true_pose_from_drifted_odometry_and_late_fixes():
    p = SimLocalisationParams(odom_drift=OdomDriftParams(enabled=True, curvature_sigma=0.1),
                              amcl_pose=AmclPoseParams(enabled=True, position_sigma_m=0.0,
                                                       yaw_sigma_rad=0.0))
    sim = SimLocalisation(p, np.zeros((2, 3)), seed=3)
    locs = [MapLocaliser(LocalisationParams(pose_topic="amcl_pose")) for _ in range(2)]
    for k in range(150):
        t = 0.1 * k
        if k:
            drive(sim, 1, 0.8, 0.2)
        odom = sim.odometry(sim.truth)
        for i, loc in enumerate(locs):
            loc.add_odom(t, odom[i])
        for f in sim.fixes(t, np.ones(2, bool)):
            locs[f.robot].add_map_pose(f.stamp, f.pose)
    raw = np.hypot(*(odom - sim.truth)[:, :2].T)
    fixed = np.array([np.hypot(*(loc.to_map(t, odom[i]) - sim.truth[i])[:2])
                      for i, loc in enumerate(locs)])
    assert np.all(raw > 0.1)
    # what is left is the drift of the last latency + period (0.4 s of a 0.8 m/s robot)
    assert np.all(fixed < 0.05)


def test_world_raycasts_from_the_mounted_lidar():
    g = StaticGeometry(segments=np.array([[2.0, -3.0, 2.0, 3.0]]), bounds=(-5, -5, 5, 5))
    sc = Scenario("wall", g, np.array([[0.0, 0.0, 0.0]]), np.array([[-3.0, 0.0]]))
    base = shared_params()
    mounted = replace(base.lidar, mount_x=-0.032, mount_y=0.0, mount_yaw=math.pi / 2)
    ahead = base.lidar.beams // 2
    centred = World(sc).scan()[0]
    assert centred[ahead] == pytest.approx(2.0, abs=1e-9)
    scan = World(sc, lidar_params=mounted).scan()[0]
    # the sensor faces +y: the wall straight ahead of the robot is its beam at -90 degrees
    quarter = base.lidar.beams // 4
    assert scan[ahead - quarter] == pytest.approx(2.032, abs=1e-9)


def test_bad_parameters_name_themselves():
    with pytest.raises(ConfigError, match="amcl_pose.rate_hz"):
        sim_localisation_params({"amcl_pose.rate_hz": 0.0})
    with pytest.raises(ConfigError, match="odom_drift.enabld"):
        sim_localisation_params({"odom_drift.enabld": True})
    with pytest.raises(ConfigError, match="mount_x"):
        replace(shared_params().lidar, mount_x=float("nan"))

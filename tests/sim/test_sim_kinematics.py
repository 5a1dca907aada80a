"""Kinematics of the differential-drive robots, through the World (pymunk) itself."""

import math

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_common.kinematics import integrate
from giant_sim.scenarios import Scenario
from giant_sim.world import ACTIVE, World


def one_robot(x=0.0, y=0.0, th=0.0, goal=(50.0, 50.0)) -> World:
    sc = Scenario("free", StaticGeometry(bounds=(-60, -60, 60, 60)), np.array([[x, y, th]]),
                  np.array([goal]))
    return World(sc)


def drive(w: World, v: float, om: float, steps: int) -> None:
    for _ in range(steps):
        w.step(np.array([[v, om]]))


def test_straight_line():
    w = one_robot(1.0, 2.0, math.pi / 2)
    drive(w, 0.5, 0.0, 10)
    np.testing.assert_allclose(w.poses[0], [1.0, 2.5, math.pi / 2], atol=1e-12)
    assert w.time == pytest.approx(1.0)
    np.testing.assert_allclose(w.world_velocities[0], [0.0, 0.5], atol=1e-12)


def test_turn_in_place():
    w = one_robot()
    drive(w, 0.0, 1.0, 10)
    np.testing.assert_allclose(w.poses[0], [0.0, 0.0, 1.0], atol=1e-12)


def test_arc_is_exact_circle():
    # v = w = 1 drives a unit circle centred at (0, 1): after t seconds (sin t, 1 - cos t).
    w = one_robot()
    drive(w, 1.0, 1.0, 20)
    t = 2.0
    np.testing.assert_allclose(w.poses[0, :2], [math.sin(t), 1 - math.cos(t)], atol=1e-12)


@pytest.mark.parametrize("cmd,expect", [((2.0, 0.0), (1.0, 0.0)), ((-1.0, 0.0), (0.0, 0.0)),
                                        ((0.0, 5.0), (0.0, 1.0)), ((0.3, -3.0), (0.3, -1.0))])
def test_limits_clamp(cmd, expect):
    w = one_robot()
    w.step(np.array([cmd]))
    np.testing.assert_allclose(w.velocities[0], expect)


def test_non_finite_command_stops_robot_and_is_counted():
    w = one_robot()
    w.step(np.array([[0.5, 0.0]]))
    x = w.poses[0, 0]
    w.step(np.array([[np.nan, 0.2]]))
    assert w.poses[0, 0] == x
    assert w.rejected_commands == 1
    assert w.status[0] == ACTIVE


def test_integrate_matches_small_euler_steps():
    p = np.array([[0.3, -0.2, 0.7]])
    exact = integrate(p, np.array([0.8]), np.array([-0.6]), 0.1)
    q = p.copy()
    for _ in range(10000):
        q = q + 1e-5 * np.array([[0.8 * math.cos(q[0, 2]), 0.8 * math.sin(q[0, 2]), -0.6]])
    np.testing.assert_allclose(exact, q, atol=1e-6)

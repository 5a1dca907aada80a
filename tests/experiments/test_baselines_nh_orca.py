"""NH-ORCA's parts against references: tracking-error bound vs simulated motion, the allowed
velocity polygon, the linear program vs brute force, obstacle polygons, RVO2's lines."""

from __future__ import annotations

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_common.kinematics import integrate
from giant_experiments.baselines import linear_program as lp
from giant_experiments.baselines import nonholonomic as nh
from giant_experiments.baselines.nh_orca import NhOrcaPolicy, real_speed_limit
from giant_experiments.baselines.static_obstacles import disc_polygons, segment_polygons
from giant_local_nav.policy_api import EpisodeContext

T, W_MAX, V_MAX = 0.4, 1.0, 1.0


def simulated_gap(speed: float, theta: float, v: float, w: float, t_turn: float) -> float:
    """Largest distance between the holonomic point (straight at ``speed`` along ``theta``)
    and the robot (arc at (v, w) for t_turn, then straight along its heading at ``speed``)."""
    dt, pose, gap = 1e-3, np.zeros((1, 3)), 0.0
    for k in range(1, int(round(3 * t_turn / dt)) + 1):
        t = k * dt
        cmd = (v, w) if t <= t_turn + 1e-12 else (speed, 0.0)
        pose = integrate(pose, np.array([cmd[0]]), np.array([cmd[1]]), dt)
        ideal = speed * t * np.array([np.cos(theta), np.sin(theta)])
        gap = max(gap, float(np.linalg.norm(pose[0, :2] - ideal)))
    return gap


@pytest.mark.parametrize("theta", [0.2, -0.35, 0.9, 2.0, -3.0])
def test_tracking_error_bound_matches_simulated_motion(theta):
    speed = 0.6
    u = speed * np.array([np.cos(theta), np.sin(theta)])
    v, w = nh.holonomic_to_unicycle(u, 0.0, T, W_MAX, V_MAX)
    t_turn = float(nh.tracking_time(theta, T, W_MAX))
    assert w == pytest.approx(theta / t_turn)
    gap = simulated_gap(speed, theta, v, w, t_turn)
    assert gap == pytest.approx(float(nh.tracking_error(speed, theta, T, W_MAX)), rel=2e-2)
    # v* is the best constant speed for the arc: others leave a larger gap
    for dv in (-0.05, 0.05):
        if v + dv >= 0:
            assert simulated_gap(speed, theta, v + dv, w, t_turn) > gap - 1e-6


def test_allowed_polygon_is_convex_contains_origin_and_keeps_the_bound():
    E = 0.1
    poly = nh.allowed_polygon(T, W_MAX, V_MAX, E, 32)
    edges = np.roll(poly, -1, axis=0) - poly
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1,
                                                                                   axis=0)[:, 0]
    assert np.all(cross > 0)                                             # strictly convex, CCW
    p, d = nh.polygon_lines(poly, 0.0)
    assert np.all(d[:, 0] * (p[:, 1] - 0) - d[:, 1] * (p[:, 0] - 0) < 0)  # origin inside
    speed, theta = np.hypot(poly[:, 0], poly[:, 1]), np.arctan2(poly[:, 1], poly[:, 0])
    assert np.all(nh.tracking_error(speed, theta, T, W_MAX) <= E + 1e-9)
    assert speed.max() == pytest.approx(V_MAX)                           # full speed ahead
    assert speed[np.argmin(np.abs(np.abs(theta) - np.pi))] < 0.05        # almost none behind


def brute_force(points, dirs, radius, pref):
    """Closest feasible point to pref on a fine grid of the speed disc (None if none)."""
    g = np.linspace(-radius, radius, 801)
    X, Y = np.meshgrid(g, g)
    cand = np.column_stack([X.ravel(), Y.ravel()])
    ok = np.hypot(cand[:, 0], cand[:, 1]) <= radius
    for p, d in zip(points, dirs, strict=True):
        ok &= d[0] * (p[1] - cand[:, 1]) - d[1] * (p[0] - cand[:, 0]) <= 0
    if not ok.any():
        return None
    c = cand[ok]
    return c[np.argmin(np.linalg.norm(c - pref, axis=1))]


@pytest.mark.parametrize("seed", range(8))
def test_linear_program_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 7))
    normal_angle = rng.uniform(-np.pi, np.pi, k)
    n = np.column_stack([np.cos(normal_angle), np.sin(normal_angle)])
    offset = rng.uniform(0.05, 0.8, k)                # half-planes n.u <= offset (hold origin)
    points = n * offset[:, None]
    dirs = np.column_stack([-n[:, 1], n[:, 0]])
    pref = rng.uniform(-1.2, 1.2, 2)
    u, feasible = lp.solve(points, dirs, 0, 1.0, pref)
    ref = brute_force(points, dirs, 1.0, pref)
    assert feasible and ref is not None
    assert np.linalg.norm(u - pref) == pytest.approx(np.linalg.norm(ref - pref), abs=5e-3)
    assert np.all(n @ u <= offset + 1e-9) and np.hypot(*u) <= 1.0 + 1e-9


def test_linear_program_keeps_hard_lines_when_infeasible():
    # hard: u_x <= 0.2; soft: u_x >= 0.5 and u_y <= 0.3 (feasible side = left of direction)
    points = np.array([[0.2, 0.0], [0.5, 0.0], [0.0, 0.3]])
    dirs = np.array([[0.0, 1.0], [0.0, -1.0], [-1.0, 0.0]])
    u, feasible = lp.solve(points, dirs, 1, 1.0, np.array([1.0, 0.0]))
    assert not feasible
    # the hard line holds and the worst soft violation is the least possible (0.3, at x = 0.2)
    assert u[0] == pytest.approx(0.2, abs=1e-6)
    assert u[1] <= 0.3 + 1e-9 and np.hypot(*u) <= 1.0 + 1e-9


def test_real_speed_limit():
    # half-plane u_x <= 0.3 (through (0.3, 0), direction +y keeps the left = x < 0.3)
    p, d = np.array([[0.3, 0.0]]), np.array([[0.0, 1.0]])
    assert real_speed_limit(p, d, np.array([1.0, 0.0]), 0.0) == pytest.approx(0.3)
    assert real_speed_limit(p, d, np.array([0.0, 1.0]), 0.0) == np.inf     # parallel
    assert real_speed_limit(p, d, np.array([-1.0, 0.0]), 0.0) == np.inf    # away
    p0 = np.array([[0.0, 0.0]])                                            # through origin
    assert real_speed_limit(p0, d, np.array([1.0, 0.0]), 0.0) == 0.0


def test_obstacle_polygons_are_ccw_and_contain_the_obstacle():
    for poly in segment_polygons(np.array([[0.0, 0.0, 2.0, 1.0]]), 0.02) + \
            disc_polygons(np.array([[1.0, 2.0, 0.5]]), 12):
        x, y = poly[:, 0], poly[:, 1]
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0      # CCW
    disc = disc_polygons(np.array([[1.0, 2.0, 0.5]]), 12)[0]
    mid = 0.5 * (disc + np.roll(disc, -1, axis=0))                          # edge midpoints
    assert np.linalg.norm(mid - [1.0, 2.0], axis=1).min() == pytest.approx(0.5)


def test_rvo2_lines_see_walls_and_neighbours():
    geom = StaticGeometry(bounds=(-5, -5, 5, 5))
    geom.add_segments(np.array([[1.0, -2.0, 1.0, 2.0]]))           # wall at x = 1
    pol = NhOrcaPolicy()
    pol.reset(EpisodeContext.from_params(geom, 3))
    nb = np.array([[0.0, 1.0, 0.0, -1.0]])                          # one coming down at us
    pts, dirs, n_obst = pol._orca_lines(np.zeros(2), np.array([1.0, 0.0]), nb, 0.3)
    assert n_obst >= 1 and len(pts) == n_obst + 1
    # the wall forbids driving through it within the obstacle horizon
    u = np.array([1.0, 0.0])
    violated = dirs[:n_obst, 0] * (pts[:n_obst, 1] - u[1]) - dirs[:n_obst, 1] * (
        pts[:n_obst, 0] - u[0]) > 0
    assert violated.any()
    # pool reuse: a later query with fewer neighbours sees no stale agent
    pts2, _, n2 = pol._orca_lines(np.array([-4.0, 0.0]), np.zeros(2), np.zeros((0, 4)), 0.3)
    assert len(pts2) == n2 == 0
    # a neighbour beyond neighbor_dist gets no line; the wall still does
    far = np.array([[-pol.cfg.neighbor_dist_m - 0.5, 0.0, 0.0, 0.0]])
    pts3, _, n3 = pol._orca_lines(np.zeros(2), np.zeros(2), far, 0.3)
    assert len(pts3) == n3 >= 1

"""Collision and goal events, freezing, noise and determinism of the World."""

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_sim.scenarios import Scenario, load_scenario
from giant_sim.world import ACTIVE, ARRIVED, COLLIDED, World

H = 0.1 / 4  # substep length with the default 4 substeps


def world(starts, goals, segments=(), discs=()) -> World:
    g = StaticGeometry(segments=np.array(segments).reshape(-1, 4),
                       discs=np.array(discs).reshape(-1, 3), bounds=(-5, -5, 5, 5))
    return World(Scenario("t", g, np.array(starts, float), np.array(goals, float)))


def run(w: World, cmd, steps):
    for _ in range(steps):
        w.step(np.tile(cmd, (w.n, 1)))


def test_wall_collision_time_and_freeze():
    w = world([[0.0, 0.0, 0.0]], [[-4.0, 0.0]], segments=[[1.0, -2.0, 1.0, 2.0]])
    run(w, [1.0, 0.0], 12)
    assert w.status[0] == COLLIDED and w.collided_with[0] == "static"
    # Touching means centre closer than 0.2 m to the wall: travel > 0.8 m at 1 m/s.
    assert 0.8 <= w.event_time[0] <= 0.8 + H + 1e-9
    frozen = w.poses.copy()
    run(w, [1.0, 0.0], 5)
    np.testing.assert_array_equal(w.poses, frozen)


def test_obstacle_collision():
    w = world([[0.0, 0.0, 0.0]], [[-4.0, 0.0]], discs=[[1.5, 0.0, 0.5]])
    run(w, [1.0, 0.0], 12)
    assert w.status[0] == COLLIDED
    assert 0.8 <= w.event_time[0] <= 0.8 + H + 1e-9


def test_head_on_robots_both_collide_at_same_time():
    w = world([[-1.0, 0.0, 0.0], [1.0, 0.0, np.pi]], [[4, 4], [-4, -4]])
    run(w, [0.5, 0.0], 20)
    assert list(w.status) == [COLLIDED, COLLIDED]
    # Gap of 1.6 m closes at 1 m/s.
    assert w.event_time[0] == w.event_time[1]
    assert 1.6 <= w.event_time[0] <= 1.6 + H + 1e-9
    assert w.collided_with == ["robot_1", "robot_0"]


def test_goal_reached_time_and_freeze():
    w = world([[0.0, 0.0, 0.0]], [[1.0, 0.0]])
    run(w, [0.5, 0.0], 30)
    assert w.status[0] == ARRIVED
    assert 1.6 - 1e-9 <= w.event_time[0] <= 1.6 + H + 1e-9
    assert w.poses[0, 0] == pytest.approx(0.8, abs=0.5 * H + 1e-9)
    assert w.done


def test_arrived_robot_stays_an_obstacle():
    # Robot 0 arrives and is frozen; robot 1 then drives into it and is the one that collided.
    w = world([[0.0, 0.0, 0.0], [3.0, 0.0, np.pi]], [[0.5, 0.0], [-4.0, 0.0]])
    for _ in range(60):
        w.step(np.array([[0.5, 0.0], [0.5, 0.0]]))
    assert w.status[0] == ARRIVED and w.status[1] == COLLIDED
    assert w.collided_with[1] == "robot_0"


def test_noise_is_seeded_and_only_on_observations():
    sc = load_scenario("random", agents=5, seed=3)
    a, b, c = (World(sc, seed=s, noise=True) for s in (1, 1, 2))
    oa, ob, oc = a.observe(), b.observe(), c.observe()
    np.testing.assert_array_equal(oa.scans, ob.scans)
    np.testing.assert_array_equal(oa.poses, ob.poses)
    assert not np.array_equal(oa.scans, oc.scans)
    truth = a.scan()
    np.testing.assert_array_equal(a.poses, sc.starts)  # ground truth untouched
    err = np.abs(oa.poses[:, :2] - a.poses[:, :2])
    assert np.all(err <= 0.1) and np.any(err > 0.0)
    clean = World(sc, noise=False).observe()
    np.testing.assert_array_equal(clean.scans, truth)


def test_lidar_noise_statistics():
    sc = load_scenario("random", agents=25, seed=0)
    w = World(sc, seed=0, noise=True)
    truth = w.scan()
    rel = []
    for _ in range(20):
        o = w.observe()
        hit = truth < 3.4
        rel.append((o.scans[hit] - truth[hit]) / truth[hit])
    rel = np.concatenate(rel)
    assert np.std(rel) == pytest.approx(0.035, rel=0.1)
    assert abs(np.mean(rel)) < 0.003


def test_deterministic_episode():
    sc = load_scenario("circle", agents=8, seed=4)
    runs = []
    for _ in range(2):
        w = World(sc, seed=4, noise=True)
        rng = np.random.default_rng(0)
        for _ in range(30):
            w.step(np.column_stack([rng.uniform(0, 1, 8), rng.uniform(-1, 1, 8)]))
        runs.append((w.poses.copy(), w.status.copy(), w.observe().scans))
    for x, y in zip(runs[0], runs[1], strict=True):
        np.testing.assert_array_equal(x, y)
    assert np.any(runs[0][1] == ACTIVE) or np.any(runs[0][1] != ACTIVE)


def test_polygon_obstacle_contacts_lidar_and_grid():
    from giant_sim.occupancy import OCCUPIED, occupancy_grid

    g = StaticGeometry(bounds=(-3, -3, 3, 3))
    g.add_polygon(np.array([[1.0, -0.5], [2.0, -0.5], [2.0, 0.5], [1.0, 0.5]]))
    w = World(Scenario("poly", g, np.array([[0.0, 0.0, 0.0]]), np.array([[-2.0, 0.0]])))
    assert w.scan()[0, 60] == pytest.approx(1.0, abs=1e-12)   # the face at x = 1
    run(w, [1.0, 0.0], 12)
    assert w.status[0] == COLLIDED and 0.8 <= w.event_time[0] <= 0.8 + H + 1e-9
    gm = occupancy_grid(g, 0.05)
    inside = gm.world_to_cell(np.array([1.5, 0.0]))
    assert gm.data[inside[0], inside[1]] == OCCUPIED


def test_polygon_fill_equals_the_even_odd_rule_over_every_cell():
    """The grid tests only each polygon's bounding box; the reference tests every cell centre
    of the grid (the even-odd rule, written out here), for concave, partly-outside and
    grid-aligned polygons: the occupied cells must be exactly the same."""
    from giant_sim.occupancy import OCCUPIED, occupancy_grid

    def inside(px: float, py: float, poly: np.ndarray) -> bool:
        hit = False
        for (x1, y1), (x2, y2) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            if (y1 > py) != (y2 > py) and px < x1 + (py - y1) * (x2 - x1) / (y2 - y1):
                hit = not hit
        return hit

    polys = [np.array([[0.2, 0.2], [1.6, 0.3], [0.9, 0.9], [1.5, 1.7], [0.1, 1.4]]),  # concave
             np.array([[2.5, -0.4], [3.4, 0.5], [2.6, 1.1]]),             # beyond two bounds
             np.array([[1.0, 2.0], [2.0, 2.0], [2.0, 2.5], [1.0, 2.5]]),   # on cell edges
             np.array([[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]])]               # wholly outside
    g = StaticGeometry(bounds=(0.0, 0.0, 3.0, 3.0))
    for p in polys:
        g.polygons.append(p)              # filled only: no edge segments to mark cells
    gm = occupancy_grid(g, 0.1)
    H, W = gm.shape
    want = np.array([[any(inside((c + 0.5) * 0.1, (r + 0.5) * 0.1, p) for p in polys)
                      for c in range(W)] for r in range(H)])
    assert want.sum() > 100
    np.testing.assert_array_equal(gm.data == OCCUPIED, want)


def test_active_only_observation_traces_only_active_robots_and_changes_nothing_else():
    """``observe(active_only=True)``: a frozen robot's scan has no return, and everything else
    (the active robots' noisy scans, poses, velocities, and the noise drawn after) equals
    the full observation of an identical world."""
    sc = load_scenario("random", agents=6, seed=5)
    a, b = World(sc, seed=11, noise=True), World(sc, seed=11, noise=True)
    for w in (a, b):
        w.status[[1, 4]] = ARRIVED                  # frozen robots, still there as obstacles
    rmax = a.lidar_specs[0].range_max
    for _ in range(3):
        full, part = a.observe(), b.observe(active_only=True)
        act = a.active
        np.testing.assert_array_equal(part.scans[act], full.scans[act])
        assert np.all(part.scans[~act] == rmax)
        np.testing.assert_array_equal(part.poses, full.poses)
        np.testing.assert_array_equal(part.velocities, full.velocities)
        cmds = np.tile([0.3, 0.1], (sc.n, 1))
        a.step(cmds)
        b.step(cmds)
    # the frozen robots are still seen by the others: the same scans as a full trace
    truth = a.scan()
    np.testing.assert_array_equal(b.scan_robots(np.flatnonzero(b.active)), truth[b.active])

"""Walls with a thickness: their rectangles, their clearance, and what the LiDAR sees of
their ends (a zero-thickness wall's end is invisible end-on; a real wall's is not)."""

import math

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry, clearance, wall_rectangles
from giant_common.robot import shared_params
from giant_sim.lidar import beam_angles, scan
from giant_sim.scenarios import WALL_THICKNESS, load_scenario

SPEC = shared_params().lidar


def test_wall_rectangle_is_the_band_around_the_centre_line():
    """Clearance to a thick wall equals the distance to its centre line minus half the
    thickness beside it, and the distance to the end face's corner beyond its end."""
    t = 0.1
    line = np.array([[0.0, 0.0, 2.0, 0.0]])
    (rect,) = wall_rectangles(line, t)
    np.testing.assert_allclose(rect, [[0, -0.05], [2, -0.05], [2, 0.05], [0, 0.05]], atol=1e-15)
    area = 0.5 * np.sum(rect[:, 0] * np.roll(rect[:, 1], -1) - np.roll(rect[:, 0], -1) * rect[:, 1])
    assert area == pytest.approx(2.0 * t)                        # CCW: positive area
    g = StaticGeometry()
    g.add_walls(line, t)
    pts = np.array([[1.0, 0.5], [1.0, -0.3], [2.4, 0.0], [2.3, 0.45], [1.0, 0.0]])
    want = [0.45, 0.25, 0.4, math.hypot(0.3, 0.4), -1.0]         # last: inside the wall
    np.testing.assert_allclose(clearance(pts, g), want, atol=1e-12)
    thin = StaticGeometry()
    thin.add_walls(line, 0.0)
    np.testing.assert_allclose(thin.segments, line)
    with pytest.raises(ValueError, match="thickness"):
        g.add_walls(line, -0.1)
    with pytest.raises(ValueError, match="two distinct ends"):
        wall_rectangles(np.array([[1.0, 1.0, 1.0, 1.0]]), t)


def test_door_jambs_are_seen_from_inside_the_door():
    """A robot in the door opening, facing along the wall: the beam straight ahead returns
    from the jamb's end face at the door's half-width; with a zero-thickness wall the same
    beam passes the jamb and returns nothing (or from the room's far wall)."""
    thick = load_scenario("doorway_eval", agents=1, seed=100001)
    thin = load_scenario("doorway_eval", agents=1, seed=100001)
    half_door = 0.4
    origin = np.array([[[0.0, 0.02, 0.0]]])         # 2 cm off the wall's centre line
    ahead = int(np.argmin(np.abs(beam_angles(SPEC))))

    def ranges(sc, only_thin=False):
        segs = sc.geometry.segments
        if only_thin:     # the same layout with the door walls as their centre lines
            segs = np.vstack([segs[:4], [[-7.5, 0.0, -half_door, 0.0],
                                         [half_door, 0.0, 7.5, 0.0]]])
        return scan(origin, SPEC, segments=segs[None])[0, 0]

    r_thick = ranges(thick)
    assert r_thick[ahead] == pytest.approx(half_door, abs=1e-12)
    behind = int(np.argmin(np.abs(np.abs(beam_angles(SPEC)) - math.pi)))
    assert r_thick[behind] == pytest.approx(half_door, abs=1e-12)
    r_thin = ranges(thin, only_thin=True)
    assert r_thin[ahead] == SPEC.range_max            # 7.5 m away: beyond the LiDAR's range


def test_generated_walls_have_the_thickness():
    """Door walls and a room's inner walls are rectangles (4 edges each, filled); the outer
    walls stay lines; the door's gap is door_width between the jambs' faces."""
    d = load_scenario("doorway_eval", agents=5, seed=100002)
    assert len(d.geometry.polygons) == 2 and len(d.geometry.segments) == 4 + 8
    xs = sorted({round(v, 9) for p in d.geometry.polygons for v in p[:, 0]
                 if abs(v) < 1.0})
    assert xs == pytest.approx([-0.4, 0.4])
    ys = {round(v, 9) for p in d.geometry.polygons for v in p[:, 1]}
    assert ys == {-WALL_THICKNESS / 2, WALL_THICKNESS / 2}
    room = load_scenario("room", seed=100003)
    assert len(room.geometry.polygons) == 10 and len(room.geometry.segments) == 4 + 40
    h = room.size / 2
    for p in room.geometry.polygons:
        assert np.all(np.abs(p) <= h + 1e-12)
        side = np.hypot(*(p[3] - p[0]))
        if np.all(np.abs(p) < h - 1e-9):                    # a wall not cut by the boundary
            assert side == pytest.approx(WALL_THICKNESS, abs=1e-12)

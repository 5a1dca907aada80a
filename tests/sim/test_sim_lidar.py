"""LiDAR ranges against analytic geometry."""

import math

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_common.robot import LidarParams, shared_params
from giant_sim.lidar import beam_angles, beam_layout, scan
from giant_sim.scenarios import Scenario
from giant_sim.world import World

SPEC = shared_params().lidar


def test_default_layout_matches_paper():
    a = beam_angles(SPEC)
    assert len(a) == 120 and SPEC.range_max == 3.5
    assert a[0] == pytest.approx(-math.pi) and a[60] == pytest.approx(0.0)
    assert np.diff(a) == pytest.approx(np.full(119, 2 * math.pi / 120))


def test_wall_at_known_distance():
    seg = np.array([[[2.0, -10.0, 2.0, 10.0]]])
    r = scan(np.array([[[0.0, 0.0, 0.0]]]), SPEC, segments=seg)[0, 0]
    a = beam_angles(SPEC)
    expect = np.where(np.cos(a) > 0, 2.0 / np.maximum(np.cos(a), 1e-12), np.inf)
    expect = np.minimum(expect, SPEC.range_max)
    np.testing.assert_allclose(r, expect, atol=1e-6)
    assert r[60] == pytest.approx(2.0, abs=1e-12)


def test_disc_at_known_bearing():
    # Disc centred on beam 70's direction at 2 m; heading 0.3 rad.
    th = 0.3
    bearing = th + beam_angles(SPEC)[70]
    c = 2.0 * np.array([math.cos(bearing), math.sin(bearing)])
    discs = np.array([[[c[0], c[1], 0.3]]])
    r = scan(np.array([[[0.0, 0.0, th]]]), SPEC, discs=discs)[0, 0]
    assert r[70] == pytest.approx(1.7, abs=1e-9)
    # Neighbouring beams at +-3 degrees: exact chord formula.
    for k in (69, 71):
        d = abs(beam_angles(SPEC)[k] - beam_angles(SPEC)[70])
        expect = 2.0 * math.cos(d) - math.sqrt(0.3 ** 2 - (2.0 * math.sin(d)) ** 2)
        assert r[k] == pytest.approx(expect, abs=1e-9)
    hit = r < SPEC.range_max
    # Half-angle asin(0.3 / 2) = 8.6 degrees: beams within +-2 (of 3 degrees) hit, no others.
    assert set(np.nonzero(hit)[0]) == {68, 69, 70, 71, 72}


def test_nothing_in_range_reads_max():
    discs = np.array([[[10.0, 0.0, 1.0]]])
    seg = np.array([[[-20.0, 5.0, 20.0, 5.0]]])
    r = scan(np.zeros((1, 1, 3)), SPEC, discs=discs, segments=seg)
    assert np.all(r == SPEC.range_max)


def brute_force(o, discs, segs, spec):
    out = []
    for a in o[2] + beam_angles(spec):
        c, s = math.cos(a), math.sin(a)
        best = spec.range_max
        for x, y, rad in discs:
            dx, dy = x - o[0], y - o[1]
            b = dx * c + dy * s
            disc = b * b - (dx * dx + dy * dy - rad * rad)
            if disc >= 0 and b - math.sqrt(disc) >= 0:
                best = min(best, b - math.sqrt(disc))
        for x1, y1, x2, y2 in segs:
            ex, ey, qx, qy = x2 - x1, y2 - y1, x1 - o[0], y1 - o[1]
            den = c * ey - s * ex
            if abs(den) > 1e-15:
                t, u = (qx * ey - qy * ex) / den, (qx * s - qy * c) / den
                if t >= 0 and 0 <= u <= 1:
                    best = min(best, t)
        out.append(best)
    return np.array(out)


def random_worlds(seed: int, tries: int = 25):
    """(origin, discs, segments) of random worlds whose origin is outside every disc."""
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        discs = np.column_stack([rng.uniform(-3, 3, (8, 2)), rng.uniform(0.1, 0.6, 8)])
        segs = rng.uniform(-4, 4, (5, 4))
        o = np.array([0.0, 0.0, rng.uniform(-3, 3)])
        if not np.any(np.hypot(discs[:, 0], discs[:, 1]) <= discs[:, 2]):
            yield o, discs, segs


@pytest.mark.parametrize("spec", [SPEC, LidarParams(512, 180.0, 4.0), LidarParams(37, 270.0, 2.0)])
def test_random_worlds_match_brute_force(spec):
    checked = 0
    for o, discs, segs in random_worlds(1):
        r = scan(o[None, None], spec, discs=discs[None], segments=segs[None])[0, 0]
        np.testing.assert_allclose(r, brute_force(o, discs, segs, spec), atol=1e-6)
        checked += 1
    assert checked >= 15


def test_drl_nav_lidar_layout():
    spec = LidarParams(512, 180.0, 4.0)
    a0, inc, full = beam_layout(spec)
    assert not full and a0 == pytest.approx(-math.pi / 2)
    assert a0 + 511 * inc == pytest.approx(math.pi / 2)
    # A wall behind the robot is invisible to a forward-facing 180 degree LiDAR.
    seg = np.array([[[-1.0, -5.0, -1.0, 5.0]]])
    assert np.all(scan(np.zeros((1, 1, 3)), spec, segments=seg) == 4.0)


def test_other_robots_are_seen_and_self_is_not():
    sc = Scenario("two", StaticGeometry(bounds=(-5, -5, 5, 5)),
                  np.array([[0.0, 0.0, 0.0], [2.0, 0.0, math.pi]]), np.array([[4, 4], [-4, -4]]))
    w = World(sc)
    r = w.scan()
    assert r[0, 60] == pytest.approx(1.8, abs=1e-9)   # robot 1 ahead of robot 0
    assert r[1, 60] == pytest.approx(1.8, abs=1e-9)   # and vice versa
    assert np.sum(r[0] < SPEC.range_max) < 15          # nothing else, not itself


def test_per_robot_lidar_specs():
    sc = Scenario("two", StaticGeometry(bounds=(-5, -5, 5, 5)),
                  np.array([[0.0, 0.0, 0.0], [2.0, 0.0, math.pi]]), np.array([[4, 4], [-4, -4]]))
    drl = LidarParams(512, 180.0, 4.0)
    w = World(sc, lidar_params=[SPEC, drl])
    r1 = w.scan_robots(np.array([1]))
    assert r1.shape == (1, 512)
    assert r1[0, 256] == pytest.approx(1.8, abs=1e-3)
    with pytest.raises(ValueError, match="different LiDAR specs"):
        w.scan()


def brute_force_hits(o, discs, segs, spec):
    """Per disc, the beams whose nearest return (within range) is that disc."""
    hits = np.zeros(len(discs), dtype=int)
    for a in o[2] + beam_angles(spec):
        c, s = math.cos(a), math.sin(a)
        best, who = spec.range_max, -1
        for j, (x, y, rad) in enumerate(discs):
            dx, dy = x - o[0], y - o[1]
            b = dx * c + dy * s
            disc = b * b - (dx * dx + dy * dy - rad * rad)
            if disc >= 0 and 0 <= b - math.sqrt(disc) < best:
                best, who = b - math.sqrt(disc), j
        for x1, y1, x2, y2 in segs:
            ex, ey, qx, qy = x2 - x1, y2 - y1, x1 - o[0], y1 - o[1]
            den = c * ey - s * ex
            if abs(den) > 1e-15:
                t, u = (qx * ey - qy * ex) / den, (qx * s - qy * c) / den
                if 0 <= t < best and 0 <= u <= 1:
                    best, who = t, -1
        if who >= 0:
            hits[who] += 1
    return hits


def test_disc_hits_match_brute_force():
    """Which bodies the beams return from (what a LiDAR tracker can see), against a per-beam
    ray cast: occluded discs and discs behind walls get no beams."""
    checked = 0
    for o, discs, segs in random_worlds(2):
        r, hits = scan(o[None, None], SPEC, discs=discs[None], segments=segs[None],
                       disc_hits=True)
        np.testing.assert_array_equal(hits[0, 0], brute_force_hits(o, discs, segs, SPEC))
        np.testing.assert_array_equal(r, scan(o[None, None], SPEC, discs=discs[None],
                                              segments=segs[None]))
        checked += 1
    assert checked >= 15


def test_disc_hits_geometry():
    """A disc of radius 0.2 m 2 m ahead subtends +-5.7 degrees: 3 of the 3-degree beams; a
    second one straight behind it, and one behind a wall, are not seen."""
    o = np.array([[[0.0, 0.0, 0.0]]])
    discs = np.array([[[2.0, 0.0, 0.2], [3.0, 0.0, 0.2], [0.0, 2.0, 0.2]]])
    wall = np.array([[[-1.0, 1.0, 1.0, 1.0]]])
    _, hits = scan(o, SPEC, discs=discs, segments=wall, disc_hits=True)
    assert hits[0, 0].tolist() == [3, 0, 0]
    _, hits = scan(o, SPEC, discs=discs, disc_hits=True)
    assert hits[0, 0].tolist() == [3, 0, 3]

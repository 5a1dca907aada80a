"""The shield's two answers to beams that miss a door jamb: surface edges and the previous
scan. Scans are the simulator's exact ray casts of a doorway wall (y = 0, door |x| < 0.4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from giant_common.robot import shared_params
from giant_local_nav.shield import CollisionShield, to_current_frame, unicycle_motion
from giant_sim.lidar import beam_angles, scan

SP = shared_params()
R = SP.robot.radius
ANGLES = beam_angles(SP.lidar)
RMAX = SP.lidar.range_max
JAMB = np.array([-0.4, 0.0])
WALLS = np.array([[-5.0, 0.0, -0.4, 0.0], [0.4, 0.0, 5.0, 0.0]])


def door_scan(pose) -> np.ndarray:
    """Exact ranges (beams,) of the doorway wall from ``pose`` (x, y, heading)."""
    return scan(np.asarray(pose, dtype=float)[None, None], SP.lidar,
                segments=WALLS[None])[0, 0]


def returns_of(r: np.ndarray) -> np.ndarray:
    """The returns (P, 2) of one scan, robot frame."""
    return CollisionShield(radius=R, margin=0.03, horizon_s=0.2).obstacles(
        r[None], ANGLES, RMAX)[1]


def extensions_of(r: np.ndarray) -> np.ndarray:
    """The edge-extension points (E, 2) of one scan (gap 0.6 m, extension 0.2 m)."""
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2, edge_extension=0.2)
    return shield.obstacles(r[None], ANGLES, RMAX)[1][len(returns_of(r)):]


def robot_frame(pose, p) -> np.ndarray:
    x, y, th = pose
    d = np.asarray(p) - (x, y)
    return np.array([math.cos(th) * d[0] + math.sin(th) * d[1],
                     -math.sin(th) * d[0] + math.cos(th) * d[1]])


# Measured in doorway-10, seed 6: robot 9 at this pose drove into the left jamb. The jamb is
# at bearing 171.1 deg, between two beams: the nearest return on the wall is 0.15 m past it.
GRAZING = (-0.112, -0.045, 2.46)


def test_a_jamb_between_beams_is_missed_by_the_returns_alone():
    r = door_scan(GRAZING)
    jamb = robot_frame(GRAZING, JAMB)
    gap = np.hypot(*(returns_of(r) - jamb).T).min()
    assert gap > 0.1                                      # no return near the jamb
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2)
    out, _ = shield.limit([[0.8, 0.0]], r[None], ANGLES, RMAX)
    sweep = shield.sweep(out[:, 0], out[:, 1])[0, 0]         # the allowed motion
    assert out[0, 0] > 0.0 and np.hypot(*(sweep - jamb).T).min() < R    # it would hit


def test_edge_extension_covers_the_jamb_and_stops_the_robot():
    r = door_scan(GRAZING)
    jamb = robot_frame(GRAZING, JAMB)
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2, edge_extension=0.2)
    _, obstacles = shield.obstacles(r[None], ANGLES, RMAX)
    assert np.hypot(*(obstacles - jamb).T).min() < 0.03
    out, slowed = shield.limit([[0.8, 0.0]], r[None], ANGLES, RMAX)
    sweep = shield.sweep(out[:, 0], out[:, 1])[0, 0]
    assert slowed[0] and np.hypot(*(sweep - jamb).T).min() >= R


@pytest.mark.parametrize("pose", [GRAZING, (-0.3, -0.3, 1.2), (-0.21, -0.05, 1.85),
                                  (0.2, -0.1, 0.7), (0.0, -0.6, 1.57), (-1.0, -0.4, 0.3)])
def test_extensions_stay_on_the_wall_line_and_within_the_edge_wedge(pose):
    """For straight walls an extension is the wall's own line (up to the LiDAR noise, here
    none), and it lies between the edge return's beam and the next beam, the one that saw
    past the wall's end: never out in free space that other beams crossed."""
    r = door_scan(pose)
    ext = extensions_of(r)
    assert len(ext)
    x, y, th = pose
    world = np.column_stack([x + math.cos(th) * ext[:, 0] - math.sin(th) * ext[:, 1],
                             y + math.sin(th) * ext[:, 0] + math.cos(th) * ext[:, 1]])
    np.testing.assert_allclose(world[:, 1], 0.0, atol=1e-9)
    hit = r < RMAX
    beyond = [~np.roll(hit, -k) | (np.roll(r, -k) > r + 0.6) for k in (1, -1)]
    edge_beams = ANGLES[hit & (beyond[0] | beyond[1])]   # a neighbour saw past the wall
    assert len(edge_beams)
    inc = 2 * math.pi / len(ANGLES)
    for b in np.arctan2(ext[:, 1], ext[:, 0]):
        assert np.abs(np.angle(np.exp(1j * (edge_beams - b)))).min() <= inc + 1e-9


def test_no_edges_inside_a_closed_room():
    """Around a robot in the middle of a closed square every return has neighbours on the
    same walls: nothing is extended into the room."""
    box = np.array([[-1, -1, 1, -1], [1, -1, 1, 1], [1, 1, -1, 1], [-1, 1, -1, -1]], float)
    r = scan(np.zeros((1, 1, 3)), SP.lidar, segments=box[None])[0, 0]
    assert len(returns_of(r)) == len(ANGLES) and not len(extensions_of(r))


def test_the_previous_scan_stops_a_robot_the_current_one_blinds():
    """From the grazing pose the jamb falls between beams; 0.1 s earlier, 0.08 m back along
    the heading (driving at 0.8 m/s), a beam hit the wall right at it. With the motion
    between the scans the shield sees the jamb; without the previous scan it does not."""
    x, y, th = GRAZING
    before = (x - 0.08 * math.cos(th), y - 0.08 * math.sin(th), th)
    jamb = robot_frame(GRAZING, JAMB)
    old = door_scan(before)
    assert np.hypot(*(returns_of(old) - robot_frame(before, JAMB)).T).min() < 0.03
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2, previous_scan=True)
    motion = unicycle_motion(np.array([0.8]), np.array([0.0]), np.array([0.1]))
    out, slowed = shield.limit([[0.8, 0.0]], door_scan(GRAZING)[None], ANGLES, RMAX,
                               previous=(old[None], motion))
    sweep = shield.sweep(out[:, 0], out[:, 1])[0, 0]
    assert slowed[0] and np.hypot(*(sweep - jamb).T).min() >= R
    blind, _ = shield.limit([[0.8, 0.0]], door_scan(GRAZING)[None], ANGLES, RMAX)
    assert blind[0, 0] > out[0, 0]


def test_motion_and_frame_change_are_exact():
    rng = np.random.default_rng(1)
    v, w, dt = rng.uniform(0, 1, 8), rng.uniform(-1, 1, 8), rng.uniform(0.05, 0.3, 8)
    w[0] = 0.0
    m = unicycle_motion(v, w, dt)
    for i in range(8):                                   # Euler integration reference
        x = y = th = 0.0
        steps = 20000
        for _ in range(steps):
            x += v[i] * math.cos(th) * dt[i] / steps
            y += v[i] * math.sin(th) * dt[i] / steps
            th += w[i] * dt[i] / steps
        np.testing.assert_allclose(m[i], (x, y, th), atol=1e-4)
    # a world point seen from pose A, moved by A -> B, equals the point seen from B
    pa = np.array([0.3, -0.2, 0.4])
    pb = np.array([pa[0] + m[1, 0] * math.cos(pa[2]) - m[1, 1] * math.sin(pa[2]),
                   pa[1] + m[1, 0] * math.sin(pa[2]) + m[1, 1] * math.cos(pa[2]),
                   pa[2] + m[1, 2]])
    p = np.array([1.1, 0.7])
    got = to_current_frame(robot_frame(pa, p)[None, None], m[1:2])[0, 0]
    np.testing.assert_allclose(got, robot_frame(pb, p), atol=1e-12)


def test_shortcut_equals_brute_force_with_edges_and_previous_scan():
    """The near-point shortcut of ``limit_points`` on the full obstacle set (returns, edges,
    previous scan) gives the commands of checking every point."""
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2, previous_scan=True,
                             edge_extension=0.2)
    rng = np.random.default_rng(2)
    poses = np.column_stack([rng.uniform(-0.6, 0.6, 12), rng.uniform(-0.5, -0.2, 12),
                             rng.uniform(0.3, 2.8, 12)])
    scans = np.stack([door_scan(p) for p in poses])
    old = np.stack([door_scan(p - (0.05, 0.0, 0.0)) for p in poses])
    motion = np.tile([0.05, 0.0, 0.0], (12, 1))
    cmds = np.column_stack([rng.uniform(0, 1, 12), rng.uniform(-1, 1, 12)])
    got, _ = shield.limit(cmds, scans, ANGLES, RMAX, previous=(old, motion))
    b_now, now = shield.obstacles(scans, ANGLES, RMAX)
    b_old, old_pts = shield.obstacles(old, ANGLES, RMAX)
    rows = np.concatenate([b_now, b_old])
    pts = np.concatenate([now, to_current_frame(old_pts, motion[b_old])])
    for i in range(12):
        p = pts[rows == i]
        need = min(R + 0.03, np.hypot(*p.T).min())
        sweep = shield.sweep(cmds[i:i + 1, 0], cmds[i:i + 1, 1])[0]
        best = next(s for s, q in zip(shield.speed_scales, sweep, strict=True)
                    if np.linalg.norm(q[:, None] - p[None], axis=-1).min() >= need - 1e-9)
        assert got[i, 0] == pytest.approx(best * cmds[i, 0], abs=1e-12), i


def test_candidate_rows_are_exactly_the_rows_limit_can_change():
    """``candidates`` (the controller's skip of robots with nothing within reach) never
    drops a row the shield would slow: limiting only the candidates gives the commands of
    limiting every row, for robots near the door and far from it, with the previous scan."""
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2, previous_scan=True,
                             edge_extension=0.2)
    rng = np.random.default_rng(5)
    n = 40
    poses = np.column_stack([rng.uniform(-2.5, 2.5, n), rng.uniform(-2.5, -0.15, n),
                             rng.uniform(-math.pi, math.pi, n)])
    v, w, dt = rng.uniform(0, 1, n), rng.uniform(-1, 1, n), np.full(n, 0.1)
    motion = unicycle_motion(v, w, dt)
    scans = np.stack([door_scan(p) for p in poses])
    old = np.stack([door_scan(p - m) for p, m in zip(poses, motion, strict=True)])  # nearby
    cmds = np.column_stack([rng.uniform(0, 1, n), rng.uniform(-1, 1, n)])
    full, slowed = shield.limit(cmds, scans, ANGLES, RMAX, previous=(old, motion))
    near = shield.candidates(cmds, scans, old, np.abs(v) * dt)
    assert 0 < near.sum() < n and slowed.any()                  # both kinds of robot occur
    part = cmds.copy()
    part[near], _ = shield.limit(cmds[near], scans[near], ANGLES, RMAX,
                                 previous=(old[near], motion[near]))
    np.testing.assert_array_equal(part, full)
    assert not slowed[~near].any()


def test_bad_edge_extension_is_named():
    with pytest.raises(ValueError, match="edge extension"):
        CollisionShield(radius=R, margin=0.03, horizon_s=0.2, edge_extension=-0.1)

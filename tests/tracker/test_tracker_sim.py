"""giant_tracker on the simulator (giant_sim.World with the paper's noise), and the scoring
of ``giant_bench tracker`` checked on hand-made cases."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("giant_sim.world")

from giant_bringup.bench import tracker as bench  # noqa: E402


def test_tracker_in_the_simulator_sees_the_robots_not_the_walls() -> None:
    """Doorway scenario: walls, a door, ten robots under evaluation noise for 8 s."""
    s = bench.evaluate("doorway_eval", 10, seed=1, steps=80)
    r = s.summary()
    assert s.gt > 500, "too few robots in view to judge"
    assert r["mota"] >= 0.85, r
    assert r["static_fp_per_scan"] <= 0.01, r
    assert r["motp_m"] <= 0.1, r
    assert r["vel_rmse_mps"] <= 0.3, r


def test_tracker_without_map_in_the_simulator() -> None:
    """Same world, no map: static returns are learnt, walls still never become tracks."""
    s = bench.evaluate("doorway_eval", 10, seed=2, steps=60, use_map=False)
    r = s.summary()
    assert r["static_fp_per_scan"] <= 0.02, r
    assert s.matches > 0.5 * s.gt, (s.matches, s.gt)


def _track(tid: int, x: float, y: float, vx: float = 0.0, age: float = 2.0):
    return SimpleNamespace(id=tid, centre=np.array([x, y]), velocity=np.array([vx, 0.0]),
                           age_s=age)


def test_clear_mot_scoring() -> None:
    """Misses, false positives, identity switches and MOTP counted as CLEAR-MOT defines."""
    score, obs = bench.Score(), bench.Observer()
    gt_idx = np.array([1, 2])
    gt_pos = np.array([[1.0, 0.0], [0.0, 2.0]])
    gt_vel = np.array([[0.5, 0.0], [0.0, 0.0]])
    everyone = np.array([[1.0, 0.0], [0.0, 2.0], [9.0, 9.0]])
    # Scan 1: robot 1 matched by track 7 (0.1 m off), robot 2 missed, a phantom far away.
    obs.score(score, [_track(7, 1.1, 0.0, 0.4), _track(8, 5.0, 5.0)], gt_idx, gt_pos, gt_vel,
              everyone)
    # Scan 2: robot 1 now matched by track 9 -> one identity switch; robot 2 by track 10.
    obs.score(score, [_track(9, 1.0, 0.2, 0.5), _track(10, 0.0, 2.0, age=0.5)], gt_idx, gt_pos,
              gt_vel, everyone)
    assert (score.gt, score.matches, score.misses, score.false_pos) == (4, 3, 1, 1)
    assert score.id_switches == 1
    assert score.static_fp == 1                        # the phantom is far from every robot
    r = score.summary()
    assert r["mota"] == pytest.approx(1 - (1 + 1 + 1) / 4, abs=1e-4)   # rounded to 4 places
    assert r["motp_m"] == pytest.approx((0.1 + 0.2 + 0.0) / 3, abs=1e-4)
    # Velocity only for tracks >= 1 s old: errors 0.1 (track 7) and 0.0 (track 9).
    assert r["vel_rmse_mps"] == pytest.approx(np.sqrt((0.1 ** 2 + 0.0) / 2), abs=1e-4)


def test_visibility_needs_a_beam() -> None:
    """A robot hidden behind another is not ground truth; the one in front is."""
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    radius = np.full(4, 0.2)
    angles = np.linspace(-np.pi, np.pi, 120, endpoint=False)
    from giant_tracker.synthetic import ray_ranges
    discs = np.column_stack([poses[1:, :2], radius[1:]])
    ranges = ray_ranges(poses[0], angles, 3.5, discs=discs)
    assert bench.visible(poses, radius, ranges, angles, 0, 3.5).tolist() == [1, 3]

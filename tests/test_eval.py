"""Evaluation metrics on hand-made episodes, reproducibility, and the table writer."""

import json

import numpy as np
import pytest
from giant_local_nav.evaluation.harness import EpisodeSpec, run_episode
from giant_local_nav.evaluation.metrics import COLLISION, STUCK, SUCCESS, aggregate, robot_records
from giant_local_nav.evaluation.table import Cell, load_cell, save_cell, write_table
from giant_sim.controllers import goal_seeking
from giant_sim.lidar import beam_angles
from giant_sim.world import ACTIVE, ARRIVED, COLLIDED


class Seek:
    """A simple policy through the harness (the built-in controller on the running target)."""

    name = "seek"

    def reset(self, ctx):
        self.ctx, self.angles = ctx, beam_angles(ctx.lidar)

    def act(self, s):
        t = np.where(np.isnan(s.targets), s.goals, s.targets)
        c = goal_seeking(s.poses, t, s.scans, self.angles, self.ctx.robot)
        c[~s.active] = 0.0
        return c


def test_metrics_each_outcome():
    status = np.array([ARRIVED, COLLIDED, ACTIVE])
    event = np.array([12.0, 3.0, np.nan])
    T = 20
    speeds = np.zeros((T, 3))
    speeds[:, 0] = 0.5
    speeds[:5, 1] = 1.0
    speeds[:, 2] = 0.1
    moving = np.ones((T, 3), bool)
    moving[5:, 1] = False
    recs = robot_records(status, event, speeds, moving, np.array([10.0, 8.0, 6.0]), 120.0)
    assert [r.outcome for r in recs] == [SUCCESS, COLLISION, STUCK]
    assert [r.travel_time_s for r in recs] == [12.0, 120.0, 120.0]
    assert [r.avg_speed_mps for r in recs] == pytest.approx([0.5, 1.0, 0.1])
    agg = aggregate(recs)
    assert agg["success_rate"] == pytest.approx(1 / 3)
    assert agg["collision_rate"] == pytest.approx(1 / 3)
    assert agg["stuck_rate"] == pytest.approx(1 / 3)
    # mean travel (12 + 120 + 120) / 3 minus mean A* length at 1 m/s (10 + 8 + 6) / 3
    assert agg["extra_time_s"] == pytest.approx(84.0 - 8.0)
    late = robot_records(np.array([ARRIVED]), np.array([130.0]), speeds[:, :1], moving[:, :1],
                         np.array([1.0]), 120.0)
    assert late[0].outcome == STUCK


def test_episode_is_reproducible_and_scored():
    spec = EpisodeSpec("doorway_eval", agents=5, seed=3, neighbours="truth")
    a, b = run_episode(Seek(), spec), run_episode(Seek(), spec)
    assert a.summary == b.summary
    assert a.summary["robots"] == 5
    assert a.summary["success_rate"] + a.summary["collision_rate"] + \
        a.summary["stuck_rate"] == pytest.approx(1.0)
    assert a.summary["extra_time_s"] > 0
    c = run_episode(Seek(), EpisodeSpec("doorway_eval", agents=5, seed=4, neighbours="truth"))
    assert c.summary != a.summary


def test_tracker_neighbour_source_runs():
    r = run_episode(Seek(), EpisodeSpec("circle_eval", agents=4, seed=0, neighbours="tracker",
                                        max_time_s=5.0))
    assert r.summary["robots"] == 4
    with pytest.raises(ValueError, match="accepted"):
        EpisodeSpec("circle_eval", neighbours="telepathy")


def test_table_writer_paper_layout(tmp_path):
    rows = []
    for method in ("nh-orca", "giant"):
        cell = Cell(method, "circle_eval", 10, "truth")
        r = run_episode(Seek(), EpisodeSpec("circle_eval", 10, 0, "truth", max_time_s=30.0))
        row = {"method": method, "scenario": "circle_eval", "agents": 10, "neighbours": "truth",
               "episodes": 1, **r.summary}
        save_cell(tmp_path, cell, row)
        assert load_cell(tmp_path, cell, 1) == row
        assert load_cell(tmp_path, cell, 2) is None     # other episode count: rerun
        rows.append(row)
    md = write_table(tmp_path, rows).read_text()
    assert "| success | nh-orca |" in md and "| success | paper GIANT | 100 | 100 | 95 |" in md
    assert "Circle (r 7.5 m) 10" in md and "Random (8 obst.) 40" in md
    assert "## Ablation" in md
    table = json.loads((tmp_path / "table.json").read_text())
    assert {tuple(sorted(r)) for r in table} == {tuple(sorted(
        ["method", "scenario", "agents", "neighbours", "episodes", "success_rate",
         "collision_rate", "stuck_rate", "extra_time_s", "avg_speed_mps"]))}

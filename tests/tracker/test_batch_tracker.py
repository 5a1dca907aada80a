"""giant_tracker.batch.TrackerBatch: N robots' trackers stepped together must give every
robot what its own Tracker gives, on simulated episodes and with bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("giant_sim.world")

from giant_sim.controllers import goal_seeking  # noqa: E402
from giant_sim.lidar import beam_angles, beam_layout  # noqa: E402
from giant_sim.occupancy import occupancy_grid  # noqa: E402
from giant_sim.scenarios import load_scenario  # noqa: E402
from giant_sim.world import ACTIVE, World  # noqa: E402
from giant_tracker.background import MapBackground  # noqa: E402
from giant_tracker.batch import TrackerBatch  # noqa: E402
from giant_tracker.params import load_params  # noqa: E402
from giant_tracker.scan import Scan  # noqa: E402
from giant_tracker.tracker import StepResult, Tracker  # noqa: E402

TOL = 1e-9
FLOATS = ("point", "centre", "velocity", "omega", "velocity_robot", "range_m", "bearing_rad",
          "age_s", "pos_std", "vel_std")


def assert_same(got: StepResult, want: StepResult, where: str) -> None:
    """Outcomes exactly (counts, reset, ids, coasting), numbers to TOL."""
    assert (got.reset, got.n_points, got.n_static_points, got.n_clusters) == (
        want.reset, want.n_points, want.n_static_points, want.n_clusters), where
    assert [(k.id, k.coasting) for k in got.tracks] == [(k.id, k.coasting)
                                                       for k in want.tracks], where
    np.testing.assert_allclose(got.ego_pose, want.ego_pose, rtol=TOL, atol=TOL, err_msg=where)
    for a, b in zip(got.tracks, want.tracks, strict=True):
        for name in FLOATS:
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=TOL, atol=TOL,
                                       err_msg=f"{where} track {a.id} {name}")


class Episode:
    """A giant_sim world under evaluation noise, driven by the goal-seeking controller; the
    map background is shared by every tracker, as in the evaluation harness."""

    def __init__(self, name: str, agents: int, seed: int) -> None:
        sc = load_scenario(name, agents=agents, seed=seed)
        self.world = World(sc, seed=seed, noise=True)
        spec = self.world.lidar_specs[0]
        a0, inc, _ = beam_layout(spec)
        self.angles = beam_angles(spec)
        self.geometry = (float(a0), float(inc), float(spec.range_min), float(spec.range_max))
        self.params = load_params()
        gm = occupancy_grid(sc.geometry, resolution=0.05, margin=0.5)
        self.background = MapBackground(gm.data, gm.resolution, gm.origin,
                                        self.params.background.occupied_threshold)

    def observe(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        obs = self.world.observe()
        ranges = np.where(obs.scans >= self.geometry[3], np.inf, obs.scans)
        return obs.time, ranges, obs.poses.copy(), obs.velocities.copy()

    def advance(self) -> None:
        obs = self.world.observe()
        w = self.world
        w.step(goal_seeking(obs.poses, w.goals, obs.scans, self.angles, w.params.robot))


def singles(ep: Episode) -> list[Tracker]:
    out = [Tracker(ep.params) for _ in range(ep.world.n)]
    for tr in out:
        tr.set_map(ep.background)
    return out


@pytest.mark.parametrize(("name", "agents", "seed", "steps"),
                         [("doorway_eval", 15, 100010, 250), ("circle_eval", 20, 100011, 200)])
def test_batch_matches_one_tracker_per_robot(name: str, agents: int, seed: int,
                                             steps: int) -> None:
    """Every robot, every step: the same tracks as its own Tracker. Robots drop out as
    they finish, and a few more are made inactive mid-episode (as the harness does with
    robots that arrived or collided), so the batch steps changing subsets."""
    ep = Episode(name, agents, seed)
    one = singles(ep)
    batch = TrackerBatch(agents, ep.params)
    batch.set_map(ep.background)
    dropped = np.zeros(agents, dtype=bool)
    published = inactive_steps = 0
    for k in range(steps):
        if k == steps // 3:
            dropped[::4] = True
        t, ranges, poses, vel = ep.observe()
        active = (ep.world.status == ACTIVE) & ~dropped
        inactive_steps += int((~active).sum())
        res = batch.step(t, Scan(ranges, *ep.geometry), poses, vel, active)
        assert res.rows.tolist() == active.nonzero()[0].tolist() and not res.errors
        for i in active.nonzero()[0].tolist():
            want = one[i].step(t, Scan(ranges[i], *ep.geometry), poses[i], vel[i])
            got = res.result(i)
            assert_same(got, want, f"step {k} robot {i}")
            np.testing.assert_allclose(res.neighbours(i), np.array(
                [[*o.point, *o.velocity] for o in want.tracks]).reshape(-1, 4), rtol=TOL,
                atol=TOL)
            published += len(want.tracks)
        for i in (~active).nonzero()[0].tolist():
            assert len(res.neighbours(i)) == 0
            with pytest.raises(KeyError):
                res.result(i)
        if ep.world.done:
            break
        ep.advance()
    assert published > 20 * agents, "too few tracks to compare"
    assert inactive_steps > 0
    # The robots not stepped any more kept their tracks, as their own trackers did.
    for i in dropped.nonzero()[0].tolist():
        assert [tr.id for tr in one[i].tracks] == batch.tracks.id[
            batch.tracks.owner == i].tolist()


def test_bad_input_for_one_robot_leaves_the_others_alone() -> None:
    """A NaN pose refuses that robot only (its own Tracker raises and keeps its state); a
    NaN twist or NaN ranges are handled per robot as Tracker handles them; an odometry jump
    clears only that robot's tracks."""
    ep = Episode("doorway_eval", 8, 100012)
    n = ep.world.n
    one = singles(ep)
    batch = TrackerBatch(n, ep.params)
    batch.set_map(ep.background)
    refused = 0
    for k in range(60):
        t, ranges, poses, vel = ep.observe()
        if k % 7 == 3:
            poses[1, 0] = math.nan
        if k % 5 == 2:
            vel[2] = [math.nan, 0.0]
        if k % 6 == 1:
            ranges[3, ::3] = math.nan
        if k == 40:
            poses[4, :2] += 5.0               # teleport: robot 4's tracker restarts
        res = batch.step(t, Scan(ranges, *ep.geometry), poses, vel)
        for i in range(n):
            try:
                want = one[i].step(t, Scan(ranges[i], *ep.geometry), poses[i], vel[i])
            except ValueError as e:
                assert i in res.errors and str(e) == res.errors[i]
                assert i not in res.rows
                with pytest.raises(ValueError, match="pose"):
                    res.result(i)
                refused += 1
                continue
            assert_same(res.result(i), want, f"step {k} robot {i}")
            if k == 40 and i == 4:
                assert "jumped" in want.reset and want.tracks == []
        ep.advance()
    assert refused == len([k for k in range(60) if k % 7 == 3])


def test_batch_needs_a_map_and_consistent_shapes() -> None:
    p = load_params()
    batch = TrackerBatch(3, p)
    scan = Scan(np.full((3, 120), np.inf), -math.pi, 2 * math.pi / 120, 0.1, 3.5)
    with pytest.raises(ValueError, match="needs a map"):
        batch.step(0.0, scan, np.zeros((3, 3)))
    batch.set_map(MapBackground(np.zeros((10, 10)), 0.1, (0.0, 0.0)))
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        batch.step(0.0, scan, np.zeros((2, 3)))
    res = batch.step(0.0, scan, np.zeros((3, 3)))
    assert res.rows.tolist() == [0, 1, 2] and len(res.owner) == 0

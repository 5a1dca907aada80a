"""The batched trainer worlds reproduce the pymunk World exactly."""

import numpy as np
import pytest
from giant_sim.batch import BatchWorld
from giant_sim.scenarios import load_scenario
from giant_sim.world import World


@pytest.mark.parametrize("name", ["random", "circle", "plus", "doorway", "room", "hallway"])
def test_parity_with_world(name):
    scs = [load_scenario(name, agents=8, seed=s) for s in (0, 1)]
    worlds = [World(s) for s in scs]
    batch = BatchWorld(scs)
    rng = np.random.default_rng(7)
    for _ in range(80):
        cmds = np.stack([rng.uniform(0, 1, (2, 8)), rng.uniform(-1, 1, (2, 8))], axis=-1)
        for k, w in enumerate(worlds):
            w.step(cmds[k])
        batch.step(cmds)
        scans = batch.scan()
        for k, w in enumerate(worlds):
            np.testing.assert_array_equal(w.status, batch.status[k])
            np.testing.assert_allclose(w.poses, batch.poses[k], atol=1e-9)
            np.testing.assert_allclose(w.scan(), scans[k], atol=1e-6)
            np.testing.assert_array_equal(np.isnan(w.event_time), np.isnan(batch.event_time[k]))
            np.testing.assert_allclose(w.event_time, batch.event_time[k], atol=1e-9)
    # Random driving must have produced events for the comparison to mean something.
    assert np.any(batch.status != 0)


def test_padding_mixed_robot_counts():
    scs = [load_scenario("plus", agents=4, seed=0), load_scenario("random", agents=10, seed=0)]
    b = BatchWorld(scs)
    assert b.poses.shape == (2, 10, 3)
    assert b.exists[0].sum() == 4
    s = b.scan()
    np.testing.assert_allclose(s[0, :4], World(scs[0]).scan(), atol=1e-9)
    assert np.all(s[0, 4:] == b.params.lidar.range_max)


def test_reset_one_world_matches_fresh_world():
    scs = [load_scenario("random", agents=6, seed=s) for s in (0, 1)]
    b = BatchWorld(scs, capacity=(10, 20, 10))
    rng = np.random.default_rng(3)
    for _ in range(10):
        b.step(np.stack([rng.uniform(0, 1, (2, 10)), rng.uniform(-1, 1, (2, 10))], axis=-1))
    new = load_scenario("doorway", agents=9, seed=4)
    b.reset_world(1, new)
    assert b.steps[1] == 0 and b.steps[0] == 10
    np.testing.assert_allclose(b.scan()[1, :9], World(new).scan(), atol=1e-9)
    with pytest.raises(ValueError, match="does not fit"):
        b.reset_world(0, load_scenario("random", agents=12, seed=0))


def test_robot_hits_are_the_beams_each_robot_blocks():
    """robot_hits[k, i, j] = the beams of robot i whose range grows when robot j is taken out
    of world k (j was the nearest return there); padded slots and self are 0."""
    from giant_sim import lidar

    scs = [load_scenario("doorway", agents=8, seed=3), load_scenario("room", agents=5, seed=4)]
    b = BatchWorld(scs)
    rng = np.random.default_rng(5)
    for _ in range(30):
        b.step(np.stack([rng.uniform(0, 1, (2, 8)), rng.uniform(-1, 1, (2, 8))], axis=-1))
    scans, hits = b.scan(robot_hits=True)
    np.testing.assert_array_equal(scans, b.scan())
    assert hits.shape == (2, 8, 8) and np.all(hits[1, 5:] == 0) and np.all(hits[1, :, 5:] == 0)
    seen = 0
    for k in range(2):
        n = int(b.exists[k].sum())
        assert np.all(np.diagonal(hits[k]) == 0)
        for j in range(n):
            keep = np.arange(n) != j
            discs = np.concatenate([np.column_stack([b.poses[k, :n, :2], b.radius[k, :n]])[keep],
                                    b.obstacles[k][b.obs_mask[k]]])
            without = lidar.scan(b.poses[k, :n][None], b.params.lidar, discs=discs[None],
                                 self_index=np.where(np.arange(n) < j, np.arange(n),
                                                     np.arange(n) - 1)[None] * keep[None]
                                 - (~keep[None]),
                                 segments=b.segments[k][b.seg_mask[k]][None])[0]
            blocked = (without > scans[k, :n] + 1e-9).sum(axis=1)
            blocked[j] = 0
            np.testing.assert_array_equal(hits[k, :n, j], blocked)
            seen += int(blocked.sum() > 0)
    assert seen >= 3

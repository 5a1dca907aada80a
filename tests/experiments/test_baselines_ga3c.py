"""GA3C-CADRL: our numpy forward pass and observation builder against the original code.

The reference pairs in ``models/ga3c_cadrl.parity.npz`` were recorded once with TensorFlow
and gym-collision-avoidance 0.0.3 (``baselines/ga3c_reference.py``, see the model card):
``net_*`` are raw inputs and the checkpoint graph's own ``Softmax:0``; ``obs_*`` are world
states run through the package's Agent, OtherAgentsStatesSensor and GA3CCADRLPolicy.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry, point_segment_distance
from giant_experiments.baselines import ga3c_checkpoint as ckpt
from giant_experiments.baselines.config import load_baseline_config
from giant_experiments.baselines.ga3c_cadrl import (
    Ga3cCadrlPolicy,
    ga3c_observation,
    ga3c_observations,
)
from giant_experiments.baselines.ga3c_network import Ga3cNetwork, default_model_path
from giant_experiments.baselines.static_obstacles import wall_discs
from giant_local_nav.policy_api import EpisodeContext, StepInput

MODELS = Path(default_model_path()).parent


@pytest.fixture(scope="module")
def net() -> Ga3cNetwork:
    return Ga3cNetwork.load()


@pytest.fixture(scope="module")
def pairs() -> dict[str, np.ndarray]:
    with np.load(MODELS / "ga3c_cadrl.parity.npz") as z:
        return {k: z[k] for k in z.files}


def test_forward_pass_matches_the_checkpoint_graph(net, pairs):
    x, ref = pairs["net_inputs"], pairs["net_probs"]
    assert len(x) >= 40 and set(x[:, 0].astype(int)) >= {0, 1, 19}   # 0..19 other agents
    p = net.probs(x)
    np.testing.assert_allclose(p, ref, atol=2e-5)
    assert np.array_equal(p.argmax(axis=1), ref.argmax(axis=1))


def test_observation_and_action_match_the_package_code(net, pairs):
    host, others, counts = pairs["obs_host"], pairs["obs_others"], pairs["obs_counts"]
    assert counts.max() > 19                       # includes clipping to the closest 19
    built = np.array([ga3c_observation(h[:2], h[2], h[3:5], h[5], h[6], o[:k], 19)
                      for h, o, k in zip(host, others, counts, strict=True)])
    np.testing.assert_allclose(built, pairs["obs_inputs"], atol=1e-5)
    probs = net.probs(built)
    np.testing.assert_allclose(probs, pairs["obs_probs"], atol=2e-5)
    a = net.actions[probs.argmax(axis=1)]
    np.testing.assert_allclose(np.column_stack([a[:, 0] * host[:, 6], a[:, 1]]),
                               pairs["obs_actions"], atol=1e-9)


def test_closest_agent_is_fed_last():
    others = np.array([[1.0, 0.0, 0, 0, 0.2], [4.0, 0.0, 0, 0, 0.2], [2.0, 1.0, 0, 0, 0.2]])
    x = ga3c_observation(np.zeros(2), 0.0, np.array([5.0, 0.0]), 0.2, 1.0, others, 2)
    rows = x[5:5 + 14].reshape(2, 7)
    assert x[0] == 2                                              # the farthest is dropped
    assert rows[-1, 0] == pytest.approx(1.0) and rows[0, 0] == pytest.approx(2.0)
    assert rows[-1, 6] == pytest.approx(1.0 - 0.4)                # surface distance


def test_stored_model_is_the_converted_checkpoint(net):
    assert net.max_others == 19 and net.input_size == 138
    np.testing.assert_array_equal(net.actions, ckpt.ga3c_actions())
    assert net.weights["lstm_kernel"].shape == (7 + 64, 4 * 64)
    assert float(net.weights["forget_bias"]) == 1.0
    assert ckpt.WHEEL_SHA256 in str(net.weights["source"])


def test_action_set_is_the_papers():
    a = ckpt.ga3c_actions()
    speeds, turns = a[:, 0], a[:, 1]
    assert sorted(set(np.round(speeds, 6))) == [0.0, 0.5, 1.0]
    np.testing.assert_allclose(np.sort(turns[speeds == 1.0]),
                               np.pi / 12 * np.array([-2, -1, 0, 1, 2]))
    np.testing.assert_allclose(np.sort(turns[speeds == 0.5]), np.pi / 6 * np.array([-1, 0, 1]))


def test_masked_crc32c_reference_value():
    # CRC-32C check value of "123456789" is 0xE3069283 (RFC 3720); TF masks it.
    crc = 0xE3069283
    masked = ((((crc >> 15) | (crc << 17)) & 0xFFFFFFFF) + 0xA282EAD8) & 0xFFFFFFFF
    assert ckpt.masked_crc32c(b"123456789") == masked


def test_protobuf_reader_decodes_varints_and_nested_messages():
    # field 1 varint 300, field 2 bytes "ab", field 5 fixed32
    msg = bytes([0x08, 0xAC, 0x02, 0x12, 0x02, ord("a"), ord("b"), 0x2D, 1, 0, 0, 0])
    assert list(ckpt.pb_fields(msg)) == [(1, 0, 300), (2, 2, b"ab"), (5, 5, b"\x01\0\0\0")]


def test_wall_discs_cover_the_walls():
    geom = StaticGeometry(bounds=(0, 0, 5, 5))
    geom.add_segments(np.array([[0.0, 0.0, 3.0, 0.0], [1.0, 1.0, 1.0, 2.7]]))
    geom.add_discs(np.array([[4.0, 4.0, 0.5]]))
    d = wall_discs(geom, radius=0.1, spacing=0.1)
    walls = d[:-1]
    samples = np.column_stack([np.linspace(0, 3, 301), np.zeros(301)])
    gap = np.linalg.norm(samples[:, None] - walls[None, :, :2], axis=-1).min(axis=1)
    assert gap.max() <= 0.05 + 1e-9                        # every wall point inside a disc
    assert point_segment_distance(walls[:, :2], geom.segments).min(axis=1).max() < 1e-9
    assert d[-1].tolist() == [4.0, 4.0, 0.5]               # round obstacles stay themselves


def test_walls_enter_as_static_agents(net):
    geom = StaticGeometry(bounds=(-5, -5, 5, 5))
    geom.add_segments(np.array([[-3.0, 0.5, 3.0, 0.5]]))
    policy = Ga3cCadrlPolicy(network=net)
    policy.reset(EpisodeContext.from_params(geom, 1))
    step = StepInput(np.zeros((1, 120)), np.array([[0.0, 0.0, 0.0]]), np.zeros((1, 2)),
                     np.array([[4.0, 0.0]]), [np.array([[0.0, 0.0], [4.0, 0.0]])],
                     np.array([[2.0, 0.0]]), [np.zeros((0, 4))], np.array([True]))
    x = policy.observations(step, np.array([0]))[0]
    k = int(x[0])
    assert k == policy.cfg.max_wall_discs
    rows = x[5:5 + 7 * k].reshape(k, 7)
    np.testing.assert_allclose(rows[:, 1], 0.5)            # all on the wall, left of the robot
    np.testing.assert_allclose(rows[:, 2:4], 0.0)          # static
    assert np.all(np.diff(rows[:, 6]) <= 1e-12)            # closest last


def _crowd(rng: np.random.Generator, counts: list[int], columns: int):
    """Robots with ``counts[r]`` other agents each, padded to ``columns`` rows of junk, the
    real rows scattered among them. Agents sit on a few rings around their robot (equal
    rounded surface distances) and every third robot has exact copies of agents with other
    velocities (full ties: only the agent order tells them apart)."""
    n = len(counts)
    pos = rng.uniform(-5, 5, (n, 2))
    heading = rng.uniform(-np.pi, np.pi, n)
    goal = pos + rng.uniform(-4, 4, (n, 2))
    goal[0] = pos[0]                                           # at its goal: no direction
    others = rng.uniform(-1e3, 1e3, (n, columns, 5))           # junk in the padding
    present = np.zeros((n, columns), bool)
    for r, k in enumerate(counts):
        ring = rng.choice([0.75, 1.5, 2.25], k)
        ang = rng.uniform(-np.pi, np.pi, k)
        agents = np.column_stack([pos[r] + ring[:, None] * np.column_stack([np.cos(ang),
                                                                             np.sin(ang)]),
                                  rng.uniform(-1, 1, (k, 2)), np.full(k, 0.2)])
        if r % 3 == 0 and k >= 4:
            agents[k // 2:k // 2 + 2, :2] = agents[:2, :2]
            agents[k // 2:k // 2 + 2, 4] = agents[:2, 4]
        cols = np.sort(rng.choice(columns, k, replace=False))
        others[r, cols], present[r, cols] = agents, True
    return pos, heading, goal, others, present


@pytest.mark.parametrize(("max_others", "horizon"), [(19, np.inf), (5, 1.8), (0, np.inf)])
def test_batched_observations_equal_the_per_robot_ones(max_others, horizon):
    rng = np.random.default_rng(7)
    counts = [0, 1, 2, 3, 19, 20, 33, 7, 0, 12] + list(rng.integers(0, 30, 30))
    pos, heading, goal, others, present = _crowd(rng, counts, 40)
    got = ga3c_observations(pos, heading, goal, 0.2, 1.0, others, present, max_others, 19,
                            horizon)
    want = np.array([ga3c_observation(pos[r], heading[r], goal[r], 0.2, 1.0,
                                      others[r][present[r]], max_others, 19, horizon)
                     for r in range(len(pos))])
    if max_others:
        assert set(want[:, 0].astype(int)) >= {0, 1, max_others}
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_batched_network_equals_one_robot_at_a_time(net, pairs):
    # Sequences of every length 0 .. 19 in one batch, shuffled. Not to 1e-9: float32 matrix
    # products round differently with the batch's row count (by ~1e-6 here), while a robot
    # fed another robot's sequence or state is off by far more than 1e-5.
    rng = np.random.default_rng(3)
    x = np.vstack([pairs["net_inputs"], pairs["obs_inputs"]])
    x = x[rng.permutation(len(x))]
    assert set(x[:, 0].astype(int)) == set(range(20))
    one = np.vstack([net.probs(row) for row in x])
    np.testing.assert_allclose(net.probs(x), one, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(net.lstm(np.zeros((3, 19, 7), np.float32),
                                           np.zeros(3, np.int32)), 0.0)


def _shown_reference(statics, position, radius, cfg):
    """The static discs one robot is shown, straight from the definition."""
    rel = statics[:, :2] - position
    gap = np.hypot(rel[:, 0], rel[:, 1]) - statics[:, 2] - radius
    sector = ((np.arctan2(rel[:, 1].copy(), rel[:, 0].copy()) + np.pi) / (2 * np.pi)
              * cfg.wall_sectors).astype(int) % cfg.wall_sectors
    best = {}
    for k in np.nonzero(gap <= cfg.wall_range_m)[0]:       # the lower index wins a tie
        if sector[k] not in best or gap[k] < gap[best[sector[k]]]:
            best[sector[k]] = k
    return statics[sorted(best.values(), key=lambda k: (gap[k], sector[k]))[:cfg.max_wall_discs]]


def test_visible_statics_match_their_definition(net):
    # Discs every 0.25 m and robots on a 0.125 m grid: many exactly equal gaps.
    geom = StaticGeometry(bounds=(-6, -6, 6, 6))
    geom.add_segments(np.array([[-4.0, 0.0, 4.0, 0.0], [1.0, -3.0, 1.0, 3.0],
                                [-5.0, -5.0, 5.0, -5.0]]))
    geom.add_discs(np.array([[-2.0, 2.0, 0.5]]))
    cfg = replace(load_baseline_config().ga3c_cadrl, wall_disc_spacing_m=0.25,
                  max_wall_discs=5)
    policy = Ga3cCadrlPolicy(config=cfg, network=net)
    policy.reset(EpisodeContext.from_params(geom, 1))
    rng = np.random.default_rng(5)
    pos = np.vstack([rng.integers(-40, 40, (60, 2)) * 0.125, [[5.5, 5.5], [1.0, 0.0]]])
    got, shown = policy.visible_statics(pos, 0.2)
    counts = shown.sum(axis=1)
    assert counts.min() == 0 and counts.max() == cfg.max_wall_discs
    np.testing.assert_array_equal(shown, np.arange(shown.shape[1]) < counts[:, None])
    for r, p in enumerate(pos):
        np.testing.assert_array_equal(got[r, :counts[r]],
                                      _shown_reference(policy.statics, p, 0.2, cfg))

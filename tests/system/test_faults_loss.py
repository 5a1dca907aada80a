"""Message loss: sim_node's ``scan_drop_fraction`` withholds a seeded share of scans, and
lockstep does not wait for the robots whose scan was lost (issue 9)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("rclpy")

from giant_bringup.faults.rig import node_rigs  # noqa: E402
from giant_sim.world import ACTIVE  # noqa: E402


@pytest.fixture(scope="module")
def sim():
    with node_rigs() as rigs:
        yield rigs["sim"].node


def _scans_sent(node) -> set[int]:
    return {i for _, _, i, is_scan in node.outbox if is_scan}


def _run(node, fraction: float, steps: int) -> tuple[np.ndarray, list[set[int]]]:
    node.cfg = dataclasses.replace(node.cfg, scan_drop_fraction=fraction)
    node.drop_rng = np.random.default_rng((node.cfg.seed, 1))
    sent, pending = np.zeros(node.world.n, dtype=int), []
    for _ in range(steps):
        node.step()
        s = _scans_sent(node)
        sent[list(s)] += 1
        pending.append(set(node.pending))
        assert node.pending <= s                    # nobody waits for a scan that was lost
    return sent, pending


def test_a_seeded_tenth_of_the_scans_is_lost_and_nobody_waits_for_them(sim) -> None:
    steps = 400
    assert np.all(sim.world.status == ACTIVE)
    dropped_before = sim.dropped_scans
    sent, pending = _run(sim, 0.1, steps)
    lost = steps * sim.world.n - sent.sum()
    assert sim.dropped_scans - dropped_before == lost
    # Binomial(800, 0.1): mean 80, sd 8.5 -- and the seed fixes the exact number.
    assert 50 <= lost <= 110
    again, _ = _run(sim, 0.1, steps)
    np.testing.assert_array_equal(again, sent)     # same seed, same losses
    none, _ = _run(sim, 0.0, 50)
    assert np.all(none == 50)
    sim.cfg = dataclasses.replace(sim.cfg, scan_drop_fraction=0.0)

"""giant_bench e2e: matching cmd_vel to scans by time window (synthetic, known answers)."""

from __future__ import annotations

import pytest
from giant_bringup.latency import ScanEvent, robot_periods, summarise

MS = 1_000_000
PERIOD = 100 * MS


def scans(steps, t0=1_000 * MS, delivery=2 * MS):
    return [ScanEvent(k, t0 + k * PERIOD, t0 + k * PERIOD + delivery) for k in steps]


def test_on_time_answers_give_their_latency():
    s = scans(range(5))
    cmds = [e.published_ns + (5 + k) * MS for k, e in enumerate(s[:4])]
    r = robot_periods(s, cmds, PERIOD)
    assert r.periods == 4 and r.missed == 0 and r.probe_lost == 0
    assert r.latencies_ms == pytest.approx([5, 6, 7, 8])


def test_late_answer_misses_its_period_and_the_later_answer_counts():
    s = scans(range(4))
    cmds = [s[0].published_ns + 10 * MS,                 # period 0 on time
            s[1].published_ns + 130 * MS,                # answer to scan 1 arrives in period 2
            s[2].published_ns + 40 * MS]                 # ... and scan 2's own answer after it
    r = robot_periods(s, cmds, PERIOD)
    assert r.periods == 3 and r.missed == 1              # period 1: its answer came late
    assert r.latencies_ms == pytest.approx([10, 40])     # the last command of period 2 counts


def test_a_slow_simulator_step_does_not_stretch_the_deadline():
    # Scan 1 is published 180 ms after scan 0: a command 150 ms after scan 0 reached the
    # simulator before its next step but is later than the 10 Hz period allows.
    s = [ScanEvent(0, 0, 0), ScanEvent(1, 180 * MS, 180 * MS), ScanEvent(2, 280 * MS, 280 * MS)]
    r = robot_periods(s, [150 * MS, 190 * MS], PERIOD)
    assert r.missed == 1 and r.latencies_ms == pytest.approx([10])


def test_scans_the_probe_lost_are_not_counted_as_periods():
    s = scans([0, 1, 3, 4])                               # step 2 never reached the probe
    cmds = [e.published_ns + 3 * MS for e in s]
    r = robot_periods(s, cmds, PERIOD)
    assert r.probe_lost == 1 and r.periods == 3 and r.missed == 0


def test_summary_figures():
    s0, s1 = scans(range(101)), scans(range(101), t0=1_001 * MS)
    lat0 = [1 + k % 10 for k in range(100)]               # 1..10 ms, each 10 times
    c0 = [e.published_ns + lat * MS for e, lat in zip(s0, lat0, strict=False)]
    c1 = [e.published_ns + 20 * MS for e in s1[:50]]     # robot 1 answers only half
    rows = [robot_periods(s0, c0, PERIOD), robot_periods(s1, c1, PERIOD)]
    out = summarise(rows, [s0, s1], cmds=len(c0) + len(c1))
    assert out["periods"] == 200 and out["missed_fraction"] == pytest.approx(50 / 200)
    assert out["latency_p50_ms"] == pytest.approx(9.0, abs=1.0)   # 150 answers: 100 + 50 x 20
    assert out["latency_max_ms"] == pytest.approx(20.0)
    assert out["cmds_per_scan"] == pytest.approx(150 / 202, abs=1e-3)
    assert out["scan_delivery_p50_ms"] == pytest.approx(2.0)
    assert out["sim_period_p99_ms"] == pytest.approx(100.0)

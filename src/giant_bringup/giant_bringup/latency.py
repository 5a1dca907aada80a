"""Scan-to-cmd_vel latency and missed control periods from observed message times (no ROS).

``cmd_vel`` is a plain geometry_msgs/Twist (what the simulator and real bases accept): it
carries no stamp saying which scan it answers. The matching therefore uses time windows, on
the host's one system clock:

- period k of robot i starts when the simulator published that robot's scan k (the DDS
  source timestamp of the scan) and ends at its deadline: the publication of scan k + 1
  (the simulator steps right before it, with whatever command it has) or one nominal
  period after the start, whichever is earlier;
- the cmd_vel of period k is the **last** one received (DDS reception time at the probe, a
  subscriber like the simulator) inside the period; latency = its reception time - the scan's
  publication time. Taking the last one is conservative: when local_nav catches up after a
  stall it answers the stale scan and the new one in quick succession, and the later
  command is the answer to scan k;
- a period with no command before its deadline is missed.

What this cannot see: if local_nav falls more than a period behind for several periods in a
row, period k can be credited with the late answer to scan k - 1; its latency is then
underestimated and the missed fraction is a lower bound. That state is visible in
``cmds_per_scan``: local_nav answers every scan once (several pending scans of one robot
are answered once, with the newest), so a value below 1 means scans went unanswered.

Periods whose scan the probe itself did not receive (best-effort delivery) are not counted
and are reported separately, so a probe problem is not mistaken for a control-loop one.
"""

from __future__ import annotations

from bisect import bisect_left
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ScanEvent:
    """One scan as the probe saw it."""

    step: int            # simulator step index (header stamp / dt)
    published_ns: int    # DDS source timestamp (simulator's publish call), system clock
    received_ns: int     # DDS reception time at the probe


@dataclass
class RobotPeriods:
    """Per-period outcome of one robot."""

    latencies_ms: list[float]
    missed: int
    periods: int
    probe_lost: int      # steps whose scan the probe never saw


def robot_periods(scans: list[ScanEvent], cmd_received_ns: list[int],
                  period_ns: int) -> RobotPeriods:
    """Match one robot's commands to its scans (see the module docstring)."""
    scans = sorted(scans, key=lambda s: s.step)
    cmds = sorted(cmd_received_ns)
    lat: list[float] = []
    missed = 0
    lost = 0
    for a, b in zip(scans, scans[1:], strict=False):
        lost += max(0, b.step - a.step - 1)
        deadline = min(b.published_ns, a.published_ns + period_ns)
        j = bisect_left(cmds, deadline) - 1          # last command before the deadline
        if j >= 0 and cmds[j] >= a.published_ns:
            lat.append((cmds[j] - a.published_ns) * 1e-6)
        else:
            missed += 1
    return RobotPeriods(lat, missed, max(len(scans) - 1, 0), lost)


def summarise(per_robot: list[RobotPeriods], scans: list[list[ScanEvent]],
              cmds: int) -> dict:
    """Bench figures: latency p50/p99 (ms), missed fraction and what explains them.

    ``cmds`` is the number of cmd_vel messages received over the same scans.
    """
    lat = np.array([x for r in per_robot for x in r.latencies_ms])
    periods = sum(r.periods for r in per_robot)
    missed = sum(r.missed for r in per_robot)
    delivery = np.array([(s.received_ns - s.published_ns) * 1e-6 for ss in scans for s in ss])
    gaps = np.concatenate([np.diff(sorted(s.published_ns for s in ss)) * 1e-6
                           for ss in scans if len(ss) > 1] or [np.zeros(0)])

    def pct(a: np.ndarray, q: float) -> float | None:
        return round(float(np.percentile(a, q)), 2) if a.size else None

    return {
        "latency_p50_ms": pct(lat, 50), "latency_p99_ms": pct(lat, 99),
        "latency_max_ms": round(float(lat.max()), 2) if lat.size else None,
        "missed_fraction": round(missed / periods, 4) if periods else None,
        "periods": periods,
        "cmds_per_scan": round(cmds / max(sum(len(ss) for ss in scans), 1), 3),
        "probe_lost_scans": sum(r.probe_lost for r in per_robot),
        "scan_delivery_p50_ms": pct(delivery, 50), "scan_delivery_p99_ms": pct(delivery, 99),
        "sim_period_p50_ms": pct(gaps, 50), "sim_period_p99_ms": pct(gaps, 99),
    }

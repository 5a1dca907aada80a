"""Lockstep input synchronisation for local_nav_node (no ROS here; the node feeds it).

In lockstep the simulator publishes step k's odometry and scan and waits for every robot's
cmd_vel; the tracker answers the same scan with ``tracked_clusters`` a few milliseconds
later. Answering the scan at once would act on the clusters of step k - 1 (and sometimes on
the odometry of step k - 1): the robot would not do what the in-process evaluation does,
where the policy sees the tracker's output for the very scan it acts on. With
``sync_inputs`` the node therefore holds each robot's scan until its odometry and (when it
uses neighbours) its clusters with the same stamp have arrived, and answers then; if they do
not come within ``sync_timeout_s`` (wall clock) the robot is answered with a stop, the
documented safe fallback, rather than left waiting.

Waiting happens here, in the policy node, and not in the simulator, because only this node
knows which inputs its answer depends on (with ``neighbour_source: none`` it needs no
clusters), and because the simulator's protocol stays "one cmd_vel per scan" for any
controller. Each scan is answered at most once: a scan the simulator re-sends while waiting
for another robot is ignored, so no second answer can be counted for the next step.
"""

from __future__ import annotations

import numpy as np

STAMP_EPS = 1e-4
"""Seconds: stamps closer than this are the same instant (the tracker uses the same)."""


class InputSync:
    """Which robots' scans may be answered now, in lockstep.

    ``waiting`` maps a robot to (scan stamp, wall time it arrived). Times are plain floats:
    stamps in the node's clock, wall times from ``time.monotonic``.
    """

    def __init__(self, n: int, timeout_s: float, need_neighbours: bool) -> None:
        if not timeout_s > 0.0:
            raise ValueError(f"sync_timeout_s must be > 0, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.need_neighbours = bool(need_neighbours)
        self.waiting: dict[int, tuple[float, float]] = {}
        self.answered = np.full(n, -np.inf)   # stamp of each robot's last answered scan

    def is_new(self, i: int, stamp: float) -> bool:
        """False for a scan already answered or already held (a re-send: the caller ignores
        it, so it neither enters the scan history twice nor gets a second answer)."""
        if stamp <= self.answered[i] + STAMP_EPS:
            return False
        held = self.waiting.get(i)
        return held is None or abs(held[0] - stamp) > STAMP_EPS

    def hold(self, i: int, stamp: float, wall: float) -> None:
        """Hold robot ``i``'s new scan until its inputs are complete. A newer scan replaces a
        held one (the simulator stepped without this robot's answer)."""
        self.waiting[i] = (float(stamp), float(wall))

    def complete(self, odom_time: np.ndarray, neighbours_time: np.ndarray) -> list[int]:
        """Waiting robots whose odometry (and clusters) of their scan's stamp are in
        (stamps never arrived are NaN and compare false)."""
        out = []
        for i, (t, _) in self.waiting.items():
            ok = odom_time[i] >= t - STAMP_EPS
            if self.need_neighbours:
                ok = ok and neighbours_time[i] >= t - STAMP_EPS
            if ok:
                out.append(i)
        return sorted(out)

    def expired(self, wall: float) -> list[int]:
        """Waiting robots whose inputs did not all arrive within the timeout."""
        return sorted(i for i, (_, w) in self.waiting.items() if wall - w > self.timeout_s)

    def answer(self, robots) -> None:
        """``robots`` were answered (command or stop) for the scan they waited with."""
        for i in robots:
            held = self.waiting.pop(int(i), None)
            if held is not None:
                self.answered[int(i)] = held[0]

    def missing(self, i: int, odom_time: np.ndarray, neighbours_time: np.ndarray) -> str:
        """What robot ``i`` is still waiting for: 'odom' or 'neighbours' ('' if nothing)."""
        held = self.waiting.get(i)
        if held is None:
            return ""
        if not odom_time[i] >= held[0] - STAMP_EPS:
            return "odom"
        if self.need_neighbours and not neighbours_time[i] >= held[0] - STAMP_EPS:
            return "neighbours"
        return ""

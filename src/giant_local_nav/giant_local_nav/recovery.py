"""Deadlock recovery: a robot the shield has held still (or that makes no progress) backs off
and yields.

Why: in the evaluation doorway (0.8 m, exactly two robot diameters) two robots that reach the
door together stop side by side at its jambs. The collision shield (``shield``) keeps them
from touching, but neither policy yields, so both stand there until the time limit and
everyone behind them waits (doorway-15, seed 0: robots 0 and 5 at (+-0.27, -0.17) from
t = 10 s to the end). Nav2 users know the remedy: a progress checker that notices a robot
is not getting anywhere and a recovery behaviour that moves it out of the way.

The rule, per robot, decentralised (no communication, only the robot's own scan):

1. *Blocked*: the policy asks to drive forward (v > ``min_request``) and the shield lets
   none of it through. A robot blocked for longer than its *patience* -- drawn uniformly
   from ``patience_s`` each time, so two robots blocking each other do not give up at the
   same instant -- starts a recovery. Any step it is not blocked resets the clock.
   *No progress* (Nav2's progress checker) starts one too: the robot has not moved
   ``progress_radius`` from where it last did within ``progress_s`` plus its patience. A
   robot creeping against a door jamb is slowed by the shield but never stopped, so it is
   never blocked (doorway-15, seeds 110-129: 85.0 % without this rule, 96.0 % with it).
2. *Turn*: on the spot (which the shield never limits) toward the most open direction of
   its rear half (the beam whose ``clearance_beams`` neighbours have the largest minimum
   range), at most ``max_turn_s``.
3. *Retreat*: drive that way at ``retreat_speed`` for ``retreat_s``, steering to hold the
   heading; the shield still limits this motion (it cannot see a zero-thickness wall
   edge-on, the one contact seen while backing off).
4. *Wait*: stand still for a time drawn from ``wait_s``, so the other robot can pass,
   then hand control back to the policy.

The robot model has no reverse (robot.v_min = 0, as in the paper), hence turn-then-drive
rather than backing up. Plain numpy, no rclpy: ``controller.LocalNavigator`` applies it.
"""

from __future__ import annotations

import enum
import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


class Phase(enum.IntEnum):
    """Where a robot is in its recovery (NORMAL: the policy drives)."""

    NORMAL = 0
    TURN = 1
    RETREAT = 2
    WAIT = 3


@dataclass(frozen=True)
class RecoverySettings:
    """The recovery's timing and motion (local_nav.yaml ``recovery.*``)."""

    patience_s: tuple[float, float]    # blocked this long (uniform in the range) -> recover
    retreat_speed: float               # m/s while backing off
    retreat_s: float                   # s of driving away
    wait_s: tuple[float, float]        # s standing still afterwards (uniform in the range)
    progress_s: float = 10.0           # s allowed to stay within progress_radius (+ patience)
    progress_radius: float = 0.4       # m the robot must move to count as progress
    max_turn_s: float = 4.0            # s turning toward the retreat heading at most
    turn_tolerance: float = 0.25       # rad; within this the retreat starts
    turn_gain: float = 2.0             # w = gain * heading error (clipped to w_max)
    min_request: float = 0.05          # m/s the policy must ask for to count as blocked
    clearance_beams: int = 2           # a heading's clearance: min range over +- this many beams

    def __post_init__(self) -> None:
        for name in ("patience_s", "wait_s"):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi:
                raise ValueError(f"recovery {name} must be [low, high] with 0 <= low <= high "
                                 f"(s), got {[lo, hi]}")
        if not self.patience_s[0] > 0.0:
            raise ValueError(f"recovery patience_s must start above 0 s, got {self.patience_s}")
        for name in ("retreat_speed", "retreat_s", "max_turn_s", "turn_tolerance",
                     "turn_gain", "min_request", "progress_s", "progress_radius"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"recovery {name} must be > 0, got {getattr(self, name)}")
        if self.clearance_beams < 0:
            raise ValueError(f"recovery clearance_beams must be >= 0, got "
                             f"{self.clearance_beams}")


def retreat_bearing(ranges: np.ndarray, angles: np.ndarray, range_max: float,
                    width: int) -> np.ndarray:
    """Per row, the robot-frame bearing (rad) of the most open beam of the rear half.

    A beam's openness is the smallest range among it and its ``width`` neighbours on each
    side (a gap narrower than the body is not open); no return counts as ``range_max``.
    Ties go to the beam nearest straight behind.
    """
    r = np.where(np.isfinite(ranges) & (ranges < range_max), ranges, range_max)
    r = np.asarray(r, dtype=np.float64).reshape(-1, len(angles))
    open_ = r.copy()
    for k in range(1, width + 1):                     # the scan wraps around (360 degrees)
        open_ = np.minimum(open_, np.minimum(np.roll(r, k, axis=1), np.roll(r, -k, axis=1)))
    behind = np.abs(np.angle(np.exp(1j * (angles - math.pi))))    # 0 = straight behind
    score = np.where(behind <= math.pi / 2, open_ - 1e-6 * behind, -np.inf)
    return angles[np.argmax(score, axis=1)]


class DeadlockRecovery:
    """Per-robot recovery state for ``n`` robots (see the module docstring)."""

    def __init__(self, n: int, settings: RecoverySettings, seed: int | None = 0,
                 names: Sequence[str] | None = None) -> None:
        """Each robot draws from its own generator, seeded by ``seed`` and its name
        (``names``, default ``robot_<i>``): a robot draws the same whether one process
        serves the whole fleet or each robot runs its own, and robots sharing a seed still
        draw differently. ``seed`` None: fresh OS entropy."""
        self.n, self.s = n, settings
        names = [f"robot_{i}" for i in range(n)] if names is None else list(names)
        if len(names) != n:
            raise ValueError(f"recovery: {len(names)} robot names for {n} robots")
        self.rngs = [np.random.default_rng(None if seed is None else
                                           [int(seed), zlib.crc32(name.encode())])
                     for name in names]
        self.phase = np.zeros(n, dtype=np.int64)          # Phase per robot
        self.since = np.full(n, np.nan)                   # start of the blocked spell / phase
        self.until = np.full(n, np.nan)                   # end of the current phase
        self.heading = np.zeros(n)                        # retreat heading, world (odom yaw)
        self.patience = self._draw(np.arange(n), settings.patience_s)
        self.started = np.zeros(n, dtype=np.int64)        # recoveries begun, per robot
        self.ref_xy = np.zeros((n, 2))                    # progress checker: where and when
        self.ref_time = np.full(n, np.nan)                # the robot last made progress

    def reset(self, robots: np.ndarray) -> None:
        """Back to the policy, clock cleared (robot stopped, at its goal or given a new one)."""
        self.phase[robots] = Phase.NORMAL
        self.since[robots] = np.nan
        self.ref_time[robots] = np.nan

    def active(self, robots: np.ndarray) -> np.ndarray:
        """Which of ``robots`` are in a recovery now (their command is the recovery's)."""
        return self.phase[robots] != Phase.NORMAL

    def update(self, robots: np.ndarray, now: float, requested_v: np.ndarray,
               cmds: np.ndarray, pose: np.ndarray, ranges: np.ndarray, angles: np.ndarray,
               range_max: float, w_max: float) -> np.ndarray:
        """Commands (m, 2) for ``robots`` given the policy's requested forward speed and the
        shield's output ``cmds`` (m, 2); rows in a recovery get its command instead.

        The caller passes the returned rows that are in a recovery through the shield again.
        """
        idx = np.asarray(robots, dtype=np.int64)
        out = np.array(cmds, dtype=np.float64).reshape(-1, 2)
        pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
        xy, yaw = pose[:, :2], pose[:, 2]
        phase = self.phase[idx]
        normal = phase == Phase.NORMAL
        # 1. progress checker (Nav2's): moved progress_radius from the reference -> new one
        fresh = normal & (np.isnan(self.ref_time[idx]) |
                          (np.hypot(*(xy - self.ref_xy[idx]).T) > self.s.progress_radius))
        self.ref_xy[idx[fresh]], self.ref_time[idx[fresh]] = xy[fresh], now
        stalled = normal & (now - self.ref_time[idx] >= self.s.progress_s + self.patience[idx])
        # 2. blocked spells of robots the policy drives
        blocked = normal & (np.asarray(requested_v) > self.s.min_request) & (out[:, 0] <= 0.0)
        if not (blocked.any() or stalled.any()) and normal.all():   # nothing to do
            self.since[idx] = np.nan
            return out
        start = blocked & np.isnan(self.since[idx])
        self.since[idx[start]] = now
        self.since[idx[normal & ~blocked]] = np.nan
        due = (blocked & (now - self.since[idx] >= self.patience[idx])) | stalled
        if due.any():
            rows = np.flatnonzero(due)
            bearing = retreat_bearing(np.asarray(ranges)[rows], angles, range_max,
                                      self.s.clearance_beams)
            r = idx[rows]
            self.heading[r] = yaw[rows] + bearing
            self.phase[r] = Phase.TURN
            self.since[r] = now
            self.until[r] = now + self.s.max_turn_s
            self.started[r] += 1
        # 2. advance the phases (a phase whose time is up hands over to the next)
        err = np.angle(np.exp(1j * (self.heading[idx] - yaw)))
        ph = self.phase[idx]
        turned = (ph == Phase.TURN) & ((np.abs(err) < self.s.turn_tolerance) |
                                       (now >= self.until[idx]))
        self._enter(idx[turned], Phase.RETREAT, now, self.s.retreat_s)
        retreated = (ph == Phase.RETREAT) & (now >= self.until[idx])
        self._enter(idx[retreated], Phase.WAIT, now, self._draw(idx[retreated], self.s.wait_s))
        waited = (ph == Phase.WAIT) & (now >= self.until[idx])
        r = idx[waited]
        self.reset(r)
        self.patience[r] = self._draw(r, self.s.patience_s)
        # 3. commands of the robots in a recovery
        ph = self.phase[idx]
        w = np.clip(self.s.turn_gain * err, -w_max, w_max)
        out[ph == Phase.TURN] = np.column_stack([np.zeros_like(w), w])[ph == Phase.TURN]
        out[ph == Phase.RETREAT] = np.column_stack(
            [np.full_like(w, self.s.retreat_speed), w])[ph == Phase.RETREAT]
        out[ph == Phase.WAIT] = 0.0
        return out

    def _draw(self, robots: np.ndarray, interval: tuple[float, float]) -> np.ndarray:
        """One uniform draw in ``interval`` per robot, each from its own generator."""
        return np.array([self.rngs[i].uniform(*interval) for i in robots], dtype=np.float64)

    def _enter(self, robots: np.ndarray, phase: Phase, now: float, duration) -> None:
        self.phase[robots] = phase
        self.since[robots] = now
        self.until[robots] = now + np.asarray(duration, dtype=np.float64)

"""The safety layer: LiDAR collision shield and deadlock recovery between ANY method's command
and ``cmd_vel``.

Why one layer outside the methods: the paper compares GIANT, NH-ORCA, DRL-Nav and GA3C-CADRL
as they are, none with a shield. A layer inside one method's navigator would make that
method's row measure the method plus our safeguards. As one method-independent object it is
switched on or off for every method alike (``giant_eval --safety on|off``, local_nav.yaml
``safety.enabled`` for the node), so what it adds is measured per method, not assumed.

Per control step, for the robots a method drives:

1. The shield (``shield.CollisionShield``) scales the forward speed down where the commanded
   motion would bring the body within the margin of a scan return; turning is never
   limited, so it can only slow or stop a robot, never push it. Robots with nothing within
   reach (``CollisionShield.candidates``) skip it: the common case costs one comparison
   per beam, which keeps the node's policy latency.
2. The recovery (``recovery.DeadlockRecovery``) takes over a robot the shield has held still
   (or that makes no progress) for its patience: turn, drive away, wait. Its commands go
   through the shield again.

Robots the method stopped on purpose (``halted``: no plan, stale inputs, at the goal) keep
their command and their recovery starts afresh: the layer never moves a robot its method
holds for a reason.

What the layer sees is what every robot has, whatever drives it: its latest scan in one
fixed beam geometry, the scan before it with the time between (moved by odometry's twist,
see ``CollisionShield.limit``), and odometry's pose and twist. Plain numpy, no rclpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from giant_common.lidar_beams import beam_layout
from giant_common.robot import LidarParams

from giant_local_nav.recovery import DeadlockRecovery, Phase
from giant_local_nav.shield import CollisionShield, unicycle_motion

if TYPE_CHECKING:
    from giant_local_nav.params import LocalNavParams


@dataclass(frozen=True)
class SafetyInputs:
    """What the layer needs of ``m`` robots at one step (rows in the order of the robots)."""

    scans: np.ndarray                  # (m, beams) latest scan, the layer's beam geometry
    poses: np.ndarray                  # (m, 3) odometry x, y, yaw
    velocities: np.ndarray             # (m, 2) odometry v, w
    previous: np.ndarray | None = None  # (m, beams) the scan before (None: not kept)
    dt: np.ndarray | None = None       # (m,) s from ``previous`` to ``scans``; NaN: unknown

    def take(self, sel: np.ndarray) -> SafetyInputs:
        """The rows ``sel`` (a mask or indices)."""
        return SafetyInputs(self.scans[sel], self.poses[sel], self.velocities[sel],
                            None if self.previous is None else self.previous[sel],
                            None if self.dt is None else self.dt[sel])


class SafetyLayer:
    """Shield and recovery state for ``n`` robots (see the module docstring).

    ``angles`` (beams,) are the scan's beam angles relative to the heading and ``range_max``
    its no-return reading; ``w_max`` bounds the recovery's turn rate. ``recovery`` None:
    the shield alone (tests that measure what the recovery adds).
    """

    def __init__(self, n: int, shield: CollisionShield, angles: np.ndarray, range_max: float,
                 w_max: float, recovery: DeadlockRecovery | None = None) -> None:
        if recovery is not None and recovery.n != n:
            raise ValueError(f"safety layer: the recovery has {recovery.n} robot slots, "
                             f"the layer {n}")
        self.n, self.shield, self.recovery = n, shield, recovery
        self.angles = np.asarray(angles, dtype=np.float64)
        self.range_max, self.w_max = float(range_max), float(w_max)
        self.shielded = np.zeros(n, dtype=np.int64)   # commands the shield slowed, per robot

    @classmethod
    def from_params(cls, lp: LocalNavParams, n: int, *, radius: float, w_max: float,
                    lidar: LidarParams, seed: int | None = None,
                    names: Sequence[str] | None = None,
                    enabled: bool | None = None) -> SafetyLayer | None:
        """The layer local_nav.yaml configures for ``n`` robots of ``radius`` whose scans
        have ``lidar``'s beam layout; None when switched off: ``enabled``, or
        ``safety.enabled`` when ``enabled`` is None (the node's switch; the evaluation has its
        own, ``giant_eval --safety``).

        ``seed`` overrides ``recovery.seed`` (-1 there: fresh OS entropy); the recovery's
        draws depend on the seed and each robot's name only (``names``, default
        ``robot_<i>``), so one process serving the fleet draws what one per robot would.
        """
        if not (lp.safety if enabled is None else enabled):
            return None
        shield = CollisionShield(radius=float(radius), margin=lp.shield_margin_m,
                                 horizon_s=lp.shield_horizon_s,
                                 previous_scan=lp.shield_previous_scan,
                                 edge_extension=lp.shield_edge_extension_m)
        s = lp.seed if seed is None else int(seed)
        recovery = DeadlockRecovery(n, lp.recovery_settings(), seed=None if s < 0 else s,
                                    names=names)
        a0, inc, _ = beam_layout(lidar)
        return cls(n, shield, a0 + inc * np.arange(lidar.beams), lidar.range_max, w_max,
                   recovery)

    # ---------------------------------------------------------------- commands
    def apply(self, robots: Sequence[int] | np.ndarray, cmds: np.ndarray,
              inputs: SafetyInputs, now: float,
              halted: np.ndarray | None = None) -> np.ndarray:
        """The commands (m, 2) to send to ``robots`` given their method's ``cmds`` (m, 2).

        ``halted`` (m,) bool: robots the method stopped on purpose; they keep their command
        and their recovery is reset. ``inputs`` has one row per robot.
        """
        rows = np.asarray(robots, dtype=np.int64).reshape(-1)
        cmds = np.asarray(cmds, dtype=np.float64).reshape(len(rows), 2)
        if halted is None or not np.any(halted):
            return self._safeguard(rows, cmds, inputs, now) if len(rows) else cmds.copy()
        halted = np.asarray(halted, dtype=bool)
        out = cmds.copy()
        drive = ~halted
        if drive.any():
            out[drive] = self._safeguard(rows[drive], cmds[drive], inputs.take(drive), now)
        if self.recovery is not None:        # a robot that had to stop starts afresh
            self.recovery.reset(rows[halted])
        return out

    def _safeguard(self, rows: np.ndarray, cmds: np.ndarray, inputs: SafetyInputs,
                   now: float) -> np.ndarray:
        """The shield's limit on ``cmds`` of ``rows``, then the recovery's commands (shielded
        too) for the robots it has taken over."""
        shield, angles, rmax = self.shield, self.angles, self.range_max
        scans = inputs.scans
        prev_scans = dt = None
        if shield.previous_scan and inputs.previous is not None:
            # the previous scan moved by odometry's twist over the scan interval (unknown
            # interval -> no motion: a robot's first scan stands in for its previous one)
            dt = np.array(inputs.dt, dtype=np.float64).reshape(len(rows))
            dt[~np.isfinite(dt)] = 0.0
            prev_scans = inputs.previous
        # only robots with something within reach (a chord is no longer than its arc |v| dt)
        vel = inputs.velocities
        lag = None if dt is None else np.abs(vel[:, 0] * dt)   # dt may be < 0
        near = shield.candidates(cmds, scans, prev_scans, lag)
        out = cmds.copy()
        motion = np.zeros((len(rows), 3))
        moved = np.zeros(len(rows), dtype=bool)       # motion computed (once per robot)

        def previous_of(sel: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
            """The previous scans of ``sel`` and their motions since (None: not checked)."""
            if prev_scans is None:
                return None
            todo = sel & ~moved
            if todo.any():
                motion[todo] = unicycle_motion(vel[todo, 0], vel[todo, 1], dt[todo])
                moved[todo] = True
            return prev_scans[sel], motion[sel]

        if near.any():
            out[near], slowed = shield.limit(cmds[near], scans[near], angles, rmax,
                                             previous_of(near))
            np.add.at(self.shielded, rows[near][slowed], 1)
        if self.recovery is None:
            return out
        out = self.recovery.update(rows, now, cmds[:, 0], out, inputs.poses, scans, angles,
                                   rmax, self.w_max)
        act = self.recovery.active(rows)
        if act.any():
            out[act], _ = shield.limit(out[act], scans[act], angles, rmax, previous_of(act))
        return out

    # ---------------------------------------------------------------- diagnostics
    def recoveries(self, i: int) -> int:
        """Recoveries robot ``i`` has begun so far."""
        return 0 if self.recovery is None else int(self.recovery.started[i])

    def phase(self, i: int) -> str:
        """Robot ``i``'s recovery phase (normal, turn, retreat, wait); "" without recovery."""
        return "" if self.recovery is None else Phase(int(self.recovery.phase[i])).name.lower()


class ScanPairs:
    """Each robot's latest two scans and their times, for callers that keep no scan history
    (the evaluation harness feeds the layer from the simulator's scans, for any method).

    Scans are cleaned exactly as ``LocalNavigator`` cleans them for its own history
    (``observation.ScanResampler`` onto the scans' own layout: REP 117 no-returns read
    ``range_max``, float32), so the layer sees the same numbers whichever way it is fed.
    A robot's first scan stands in for its previous one (interval unknown: no motion).
    """

    def __init__(self, n: int, lidar: LidarParams) -> None:
        from giant_local_nav.lidar_layout import sim_scan_geometry
        from giant_local_nav.observation import ObservationConfig, ScanResampler

        cfg = replace(ObservationConfig.default(), beams=lidar.beams, fov_deg=lidar.fov_deg,
                      range_max=lidar.range_max)
        self.resampler = ScanResampler(cfg)
        self.geometry = sim_scan_geometry(lidar)
        self.latest = np.zeros((n, lidar.beams), dtype=np.float32)
        self.previous = np.zeros((n, lidar.beams), dtype=np.float32)
        self.time = np.full(n, np.nan)
        self.prev_time = np.full(n, np.nan)

    def push(self, robots: np.ndarray, scans: np.ndarray, t: float) -> None:
        """The scans (m, beams) of ``robots`` taken at ``t``."""
        rows = np.asarray(robots, dtype=np.int64)
        if not len(rows):
            return
        clean = self.resampler(np.asarray(scans).reshape(len(rows), -1), *self.geometry)
        first = np.isnan(self.time[rows])
        self.previous[rows] = np.where(first[:, None], clean, self.latest[rows])
        self.latest[rows] = clean
        self.prev_time[rows], self.time[rows] = self.time[rows], t

    def inputs(self, robots: np.ndarray, poses: np.ndarray,
               velocities: np.ndarray) -> SafetyInputs:
        """The layer's inputs for ``robots`` with their odometry ``poses`` and
        ``velocities`` (one row per robot)."""
        rows = np.asarray(robots, dtype=np.int64)
        return SafetyInputs(self.latest[rows], np.asarray(poses, dtype=np.float64),
                            np.asarray(velocities, dtype=np.float64), self.previous[rows],
                            self.time[rows] - self.prev_time[rows])


class SafePolicy:
    """Any ``policy_api.Policy`` with the safety layer between its commands and the robots:
    what ``giant_eval --safety on`` evaluates, for every method alike.

    The layer is built at each ``reset`` from local_nav.yaml for the episode's robots (their
    radius and turn limit, the LiDAR the method's robots carry, the episode seed for the
    recovery's draws) and fed the ACTIVE robots' scans and odometry. A policy may say which
    robots it stopped on purpose this step (optional attribute ``halted``, (N,) bool, as
    ``GiantPolicy`` does); the layer leaves those stopped. Every other attribute (``name``,
    ``path``, ``uses_neighbours``, robot and LiDAR overrides) is the wrapped policy's.
    """

    safety = True

    def __init__(self, policy, params: LocalNavParams | None = None) -> None:
        from giant_local_nav.params import local_nav_params

        self.policy = policy
        self.params = local_nav_params() if params is None else params
        self.layer: SafetyLayer | None = None
        self.scans: ScanPairs | None = None

    def __getattr__(self, name: str):
        if name == "policy":            # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.policy, name)

    def reset(self, context) -> None:
        self.policy.reset(context)
        self.layer = SafetyLayer.from_params(
            self.params, context.n_robots, radius=context.robot.radius,
            w_max=context.robot.w_max, lidar=context.lidar, seed=context.seed, enabled=True)
        self.scans = ScanPairs(context.n_robots, context.lidar)

    def act(self, step) -> np.ndarray:
        layer, scans = self.layer, self.scans
        assert layer is not None and scans is not None, "reset() before act()"
        cmds = np.array(self.policy.act(step), dtype=np.float64).reshape(step.n, 2)
        rows = np.flatnonzero(step.active)
        if not len(rows):
            return cmds
        t = float(step.time)
        scans.push(rows, np.asarray(step.scans)[rows], t)
        halted = getattr(self.policy, "halted", None)
        cmds[rows] = layer.apply(rows, cmds[rows],
                                 scans.inputs(rows, np.asarray(step.poses)[rows],
                                              np.asarray(step.velocities)[rows]),
                                 t, None if halted is None else np.asarray(halted)[rows])
        return cmds

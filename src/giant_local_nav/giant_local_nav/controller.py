"""The local navigation controller of many robots: inputs in, velocity commands out.

This is the node's whole behaviour without ROS (``node.py`` only converts messages), so the
benchmark and the tests exercise exactly what runs on a robot. Every robot keeps its latest
inputs; ``step`` builds one batched observation for the robots that are ready, runs the
policy once and returns one command per robot. Where acting would mean guessing -- no goal
or plan yet, an empty plan ("no valid plan"), inputs older than ``stale_timeout_s``, a NaN
policy output -- the command is zero and the reason is reported and counted. The safety
layer (``safety.SafetyLayer``: collision shield, deadlock recovery) is not part of it: it
sits after any method's commands (``safety_inputs`` feeds it this navigator's scans).
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from giant_local_nav.observation import (
    NeighbourGraph,
    ObservationConfig,
    PathProgress,
    RunningTarget,
    ScanHistory,
    ScanResampler,
    action_to_command,
    build_observation,
    input_names,
    neighbour_graph,
    runtime_pad,
)
from giant_local_nav.padded import PaddedRows
from giant_local_nav.safety import SafetyInputs
from giant_local_nav.validation import check_beam_count, check_nan_fraction
from giant_local_nav.variants import TRACKER

if TYPE_CHECKING:
    from giant_common.robot import RobotParams

    from giant_local_nav.params import LocalNavParams

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]


class Status(enum.Enum):
    """Why a robot got the command it got. Everything but OK and AT_GOAL is counted as a stop."""

    OK = "ok"
    AT_GOAL = "at_goal"
    NO_GOAL = "no_goal"
    NO_PLAN = "no_plan"
    EMPTY_PLAN = "empty_plan"
    PLAN_FOR_OLD_GOAL = "plan_for_old_goal"
    OFF_PLAN = "off_plan"
    NO_SCAN = "no_scan"
    STALE_SCAN = "stale_scan"
    NO_ODOM = "no_odom"
    STALE_ODOM = "stale_odom"
    NO_NEIGHBOURS = "no_neighbours"
    STALE_NEIGHBOURS = "stale_neighbours"
    BAD_OUTPUT = "bad_output"
    POLICY_ERROR = "policy_error"


_ORDER = (Status.OK, Status.NO_SCAN, Status.STALE_SCAN, Status.NO_ODOM, Status.STALE_ODOM,
          Status.NO_GOAL, Status.NO_PLAN, Status.EMPTY_PLAN, Status.PLAN_FOR_OLD_GOAL,
          Status.OFF_PLAN, Status.AT_GOAL, Status.NO_NEIGHBOURS, Status.STALE_NEIGHBOURS)
"""Readiness checks in priority order (``readiness`` reports the first that fails)."""

ERRORS = (Status.BAD_OUTPUT, Status.POLICY_ERROR)
"""Statuses that mean the policy itself failed (the node's error count)."""


class LocalNavigator:
    """Batched GIANT policy for ``n`` robots with the safety gating described above.

    Inputs are kept in per-robot rows of arrays (NaN time = never received) so that the
    gating and the observation of a whole batch are a few vectorised operations.
    """

    def __init__(self, n: int, policy: Policy, cfg: ObservationConfig, variant: str, *,
                 goal_tolerance: float, stale_timeout_s: float, use_neighbours: bool = True,
                 goal_hysteresis: float = 0.0, plan_goal_tolerance: float = math.inf,
                 max_nan_fraction: float = 1.0, max_plan_distance: float = math.inf,
                 v_max: float | None = None, w_max: float | None = None) -> None:
        self.n, self.policy, self.cfg, self.variant = n, policy, cfg, variant
        self.names = input_names(variant)
        self.goal_tolerance = float(goal_tolerance)
        self.goal_hysteresis = float(goal_hysteresis)
        self.at_goal = np.zeros(n, dtype=bool)   # reached the current goal (hysteresis)
        self.plan_goal_tolerance = float(plan_goal_tolerance)   # inf: any plan is for the goal
        self.max_nan_fraction = float(max_nan_fraction)
        self.max_plan_distance = float(max_plan_distance)        # inf: never off the plan
        self.stale_timeout = float(stale_timeout_s)
        self.needs_graph = "nodes" in self.names
        self.use_neighbours = use_neighbours and self.needs_graph
        self.v_max = cfg.v_max if v_max is None else float(v_max)
        self.w_max = cfg.w_max if w_max is None else float(w_max)
        self._lo, self._hi = np.array([0.0, -self.w_max]), np.array([self.v_max, self.w_max])
        self.resampler = ScanResampler(cfg)
        self.history = ScanHistory(n, cfg)
        self.scan_time = np.full(n, np.nan)
        self.prev_scan_time = np.full(n, np.nan)      # the scan before the latest one
        self.odom_time = np.full(n, np.nan)
        self.neighbours_time = np.full(n, np.nan)
        self.poses = np.zeros((n, 3))
        self.velocities = np.zeros((n, 2))
        self.goals = np.full((n, 2), np.nan)            # NaN: no goal received
        self.plans: list[np.ndarray | None] = [None] * n   # None: none, (0, 2): no path
        self._plan_rows = PaddedRows(n, 2)                 # the same, padded for observe()
        self.progress = PathProgress(n, cfg.path_window)  # nearest plan point so far
        self.points = [np.zeros((0, 2))] * n          # neighbours' closest points, world
        self.point_velocities = [np.zeros((0, 2))] * n  # their velocities, world
        self._neighbour_rows = PaddedRows(n, 4)           # both, padded for observe()
        self._raw: dict[int, tuple[np.ndarray, tuple]] = {}   # scans not yet resampled
        self.counts: Counter[Status] = Counter()

    @classmethod
    def from_params(cls, params: LocalNavParams, n_robots: int, policy: Policy,
                    cfg: ObservationConfig, variant: str | None = None, *, robot: RobotParams,
                    goal_tolerance: float) -> LocalNavigator:
        """The navigator ``local_nav.yaml`` (``params``) configures, for ``n_robots`` robots
        with ``robot``'s limits; ``variant`` defaults to the parameters' own.

        The node and the in-process evaluation both build it here, so the evaluation
        measures, by construction, the gating the node applies. ``goal_tolerance`` is the
        episode's (true-centre) tolerance; robots stop at ``params.stop_distance`` of it.
        """
        return cls(n_robots, policy, cfg, params.variant if variant is None else variant,
                   goal_tolerance=params.stop_distance(goal_tolerance),
                   stale_timeout_s=params.stale_timeout_s,
                   use_neighbours=params.neighbour_source == TRACKER,
                   goal_hysteresis=params.goal_hysteresis_m,
                   plan_goal_tolerance=params.plan_goal_tolerance_m,
                   max_nan_fraction=params.max_nan_fraction,
                   max_plan_distance=params.max_plan_distance_m,
                   v_max=robot.v_max, w_max=robot.w_max)

    # ---------------------------------------------------------------- inputs
    def set_scan(self, i: int, ranges: np.ndarray, angle_min: float, angle_increment: float,
                 range_min: float, range_max: float, t: float,
                 angle_max: float | None = None) -> None:
        """Queue a scan for robot ``i``'s history (ValueError now for an impossible scan).

        Resampling is deferred to the next ``step``/``observe`` so that the scans of all
        robots sharing a sensor geometry are resampled in one vectorised call.
        """
        r = self.resampler.check(ranges, angle_min, angle_increment, range_min, range_max)
        check_beam_count(r.shape[-1], float(angle_min), float(angle_increment), angle_max)
        check_nan_fraction(r, self.max_nan_fraction)
        if i in self._raw:                      # a second scan before a step: keep both
            self._push_scans()
        self._raw[i] = (r, (r.shape[-1], float(angle_min), float(angle_increment),
                            float(range_min), float(range_max)))
        self.prev_scan_time[i], self.scan_time[i] = self.scan_time[i], t

    def _push_scans(self) -> None:
        """Resample the queued scans, grouped by geometry, into the histories."""
        if not self._raw:
            return
        groups: dict[tuple, list[int]] = {}
        for i, (_, geometry) in self._raw.items():
            groups.setdefault(geometry, []).append(i)
        for (_, a0, inc, rmin, rmax), robots in groups.items():   # checked in set_scan
            if len(robots) == 1:                                  # one robot: a view, no copy
                i = robots[0]
                self.history.push(self.resampler.resample_checked(self._raw[i][0], a0, inc,
                                                                  rmin, rmax), i)
                continue
            frames = self.resampler.resample_checked(
                np.stack([self._raw[i][0] for i in robots]), a0, inc, rmin, rmax)
            self.history.push(frames, np.asarray(robots, dtype=np.int64))
        self._raw.clear()

    def set_odom(self, i: int, pose: Sequence[float], velocity: Sequence[float],
                 t: float) -> None:
        """Pose (x, y, yaw) and own velocity (v, w); ValueError if not finite."""
        pose_a = np.asarray(pose, dtype=np.float64).reshape(3)
        vel_a = np.asarray(velocity, dtype=np.float64).reshape(2)
        if not (np.all(np.isfinite(pose_a)) and np.all(np.isfinite(vel_a))):
            raise ValueError(f"odometry must be finite, got pose {pose_a}, velocity {vel_a}")
        self.poses[i], self.velocities[i], self.odom_time[i] = pose_a, vel_a, t

    def set_plan(self, i: int, points: np.ndarray) -> None:
        """Global path (P, 2) in the map frame; an empty path means 'no valid plan'."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if not np.all(np.isfinite(pts)):
            raise ValueError("plan: poses must be finite")
        old = self.plans[i]
        if old is None or not np.array_equal(old, pts):   # a re-sent plan keeps the progress
            self.progress.reset(i)
        self.plans[i] = pts
        self._plan_rows.set(i, pts)

    def set_goal(self, i: int, goal: Sequence[float]) -> None:
        """Final goal (x, y) in the map frame."""
        g = np.asarray(goal, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(g)):
            raise ValueError(f"pose.position: the goal must be finite, got {g}")
        if not np.array_equal(g, self.goals[i]):
            self.at_goal[i] = False
        self.goals[i] = g

    def set_neighbours(self, i: int, points: np.ndarray, velocities: np.ndarray,
                       t: float) -> None:
        """Dynamic neighbours of robot ``i``: closest points and velocities (K, 2), world."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
        if len(pts) != len(vel):
            raise ValueError(f"{len(pts)} neighbour points but {len(vel)} velocities")
        if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(vel))):
            raise ValueError("x, y, vx, vy: neighbour points and velocities must be finite")
        self.points[i], self.point_velocities[i], self.neighbours_time[i] = pts, vel, t
        self._neighbour_rows.set(i, np.concatenate([pts, vel], axis=1))

    def invalidate(self, i: int, what: str) -> None:
        """Forget robot ``i``'s ``what`` (scan, odom, plan, goal, neighbours): its last
        message of that kind was unusable, so the robot stands still until a good one comes
        instead of driving on an older value."""
        if what == "scan":
            self._raw.pop(i, None)
            self.scan_time[i] = self.prev_scan_time[i] = np.nan
        elif what == "odom":
            self.odom_time[i] = np.nan
        elif what == "plan":
            self.plans[i] = None
            self._plan_rows.clear(i)
        elif what == "goal":
            self.goals[i] = np.nan
            self.at_goal[i] = False
        elif what == "neighbours":
            self.neighbours_time[i] = np.nan
        else:
            raise ValueError(f"invalidate: unknown input {what!r}; accepted: scan, odom, plan, "
                             "goal, neighbours")

    # ---------------------------------------------------------------- gating
    def readiness(self, robots: Sequence[int] | int, now: float) -> list[Status]:
        """Per robot: OK if it may drive now, else the reason it must stand still."""
        idx = np.atleast_1d(np.asarray(robots, dtype=np.int64))
        code = np.zeros(len(idx), dtype=np.int64)      # index into _ORDER; 0 = OK
        limit = self.stale_timeout
        st, ot = self.scan_time[idx], self.odom_time[idx]
        goals = self.goals[idx]
        plans = [self.plans[i] for i in idx]
        checks = [
            np.isnan(st), np.abs(now - st) > limit, np.isnan(ot), np.abs(now - ot) > limit,
            np.isnan(goals[:, 0]), np.array([p is None for p in plans]),
            np.array([p is not None and len(p) == 0 for p in plans]),
            *self._plan_checks(idx, goals),
            self._at_goal(idx, goals),
        ]
        if self.use_neighbours:
            nt = self.neighbours_time[idx]
            checks += [np.isnan(nt), np.abs(now - nt) > limit]
        for k, cond in enumerate(checks, start=1):     # the first failing check names it
            code[(code == 0) & cond] = k
        return [_ORDER[c] for c in code]

    def _plan_checks(self, idx: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(plan for an old goal, off the plan) of robots ``idx``; False without a plan.

        Plan for an old goal: the plan ends farther than ``plan_goal_tolerance`` from the
        current goal: it was made for the previous goal and the planner has not answered
        the new one yet. Off the plan: farther than ``max_plan_distance`` from every point
        of the plan: the pose or the plan is wrong (garbage odometry, a plan made for
        another start); the planner replans long before a working robot gets this far
        (planner.yaml replan.distance)."""
        old = np.zeros(len(idx), dtype=bool)
        off = np.zeros(len(idx), dtype=bool)
        if not (math.isfinite(self.plan_goal_tolerance) or math.isfinite(self.max_plan_distance)):
            return old, off
        paths, lengths = self._plan_rows.gather(idx)
        has = lengths > 0
        if math.isfinite(self.plan_goal_tolerance):
            ends = paths[np.arange(len(idx)), np.maximum(lengths - 1, 0)]
            old = has & (np.hypot(*(ends - goals).T) > self.plan_goal_tolerance)  # NaN: False
        if math.isfinite(self.max_plan_distance):
            with np.errstate(over="ignore", invalid="ignore"):   # a 1e200 m pose: off plan
                d2 = np.square(paths - self.poses[idx, None, :2]).sum(axis=2)
                d2[np.arange(paths.shape[1])[None, :] >= lengths[:, None]] = np.inf
                off = has & ~(d2.min(axis=1) <= self.max_plan_distance ** 2)
        return old, off

    def _at_goal(self, idx: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Within the goal tolerance, or within tolerance + hysteresis once reached: a robot
        standing at its goal must not restart because one noisy odometry reading is 0.21 m off."""
        d = np.hypot(*(goals - self.poses[idx, :2]).T)
        reached = (d <= self.goal_tolerance) | (self.at_goal[idx] &
                                                (d <= self.goal_tolerance + self.goal_hysteresis))
        self.at_goal[idx] = reached & ~np.isnan(goals[:, 0])
        return reached

    # ---------------------------------------------------------------- policy
    def observe(self, robots: Sequence[int]) -> tuple[dict[str, np.ndarray], RunningTarget]:
        """The batched observation of ``robots`` (all must be ready)."""
        self._push_scans()
        idx = np.asarray(robots, dtype=np.int64)
        m = len(idx)
        poses = self.poses[idx]
        paths, lengths = self._plan_rows.gather(idx)         # ready: every plan non-empty
        target = self.progress.target(paths, poses, self.cfg.horizon, lengths, rows=idx)
        graph = None
        if self.needs_graph:
            rows, counts = self._neighbour_rows.gather(idx)
            if not self.use_neighbours:
                counts = np.zeros(m, dtype=np.int64)
            k = int(counts.max(initial=0))
            rows = rows[:, :k]
            valid = np.arange(k)[None, :] < counts[:, None]
            full = neighbour_graph(rows[..., :2], rows[..., 2:], poses, self.cfg, valid,
                                   pad_to=max(k, 1))
            pad = runtime_pad(full.counts, self.cfg)   # real nodes come first: drop the rest
            graph = NeighbourGraph(full.nodes[:, :pad], full.mask[:, :pad], full.counts)
        obs = build_observation(self.cfg, self.variant, self.history.frames[idx], poses,
                                self.velocities[idx], self.goals[idx], target, graph)
        return obs, target

    def step(self, robots: Sequence[int], now: float) -> tuple[np.ndarray, list[Status]]:
        """Commands (m, 2) (v m/s, w rad/s) and statuses for ``robots``; one policy call."""
        robots = list(robots)
        cmds = np.zeros((len(robots), 2))
        status = self.readiness(robots, now)
        ready = [j for j, s in enumerate(status) if s is Status.OK]
        if ready:
            try:
                obs, _ = self.observe([robots[j] for j in ready])
                actions = np.asarray(self.policy(obs), dtype=np.float64).reshape(len(ready), 2)
            except Exception:  # never let a policy failure take the robots with it
                for j in ready:
                    status[j] = Status.POLICY_ERROR
            else:
                good = np.isfinite(actions).all(axis=1)
                cmd = np.clip(action_to_command(actions, self.cfg), self._lo, self._hi)
                cmds[ready] = np.where(good[:, None], cmd, 0.0)
                for row in np.flatnonzero(~good):
                    status[ready[row]] = Status.BAD_OUTPUT
                    cmds[ready[row]] = 0.0
        self.counts.update(status)
        return cmds, status

    def safety_inputs(self, robots: Sequence[int]) -> SafetyInputs:
        """What the safety layer needs of ``robots`` after a ``step``: each one's latest and
        previous scan from the history (the model's beam layout, ``resampler.model_angles``),
        the interval between their stamps and the odometry."""
        self._push_scans()
        rows = np.asarray(robots, dtype=np.int64)
        frames = self.history.frames
        previous = frames[rows, -2] if frames.shape[1] > 1 else None
        return SafetyInputs(frames[rows, -1], self.poses[rows], self.velocities[rows],
                            previous, self.scan_time[rows] - self.prev_scan_time[rows])

    @property
    def errors(self) -> int:
        """Policy failures so far (NaN outputs and exceptions)."""
        return sum(self.counts[s] for s in ERRORS)

"""The local navigation controller of many robots: inputs in, safe velocity commands out.

This is the node's whole behaviour without ROS (``node.py`` only converts messages), so the
benchmark and the tests exercise exactly what runs on a robot. Every robot keeps its latest
inputs; ``step`` builds one batched observation for the robots that are ready, runs the
policy once and returns one command per robot. Where acting would mean guessing -- no goal
or plan yet, an empty plan ("no valid plan"), inputs older than ``stale_timeout_s``, a NaN
policy output -- the command is zero and the reason is reported and counted.
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .observation import (
    NeighbourGraph,
    ObservationConfig,
    RunningTarget,
    ScanHistory,
    ScanResampler,
    action_to_command,
    build_observation,
    input_names,
    neighbour_graph,
    running_target,
    runtime_pad,
)

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]


class Status(enum.Enum):
    """Why a robot got the command it got. Everything but OK and AT_GOAL is counted as a stop."""

    OK = "ok"
    AT_GOAL = "at_goal"
    NO_GOAL = "no_goal"
    NO_PLAN = "no_plan"
    EMPTY_PLAN = "empty_plan"
    NO_SCAN = "no_scan"
    STALE_SCAN = "stale_scan"
    NO_ODOM = "no_odom"
    STALE_ODOM = "stale_odom"
    NO_NEIGHBOURS = "no_neighbours"
    STALE_NEIGHBOURS = "stale_neighbours"
    BAD_OUTPUT = "bad_output"
    POLICY_ERROR = "policy_error"


ERRORS = (Status.BAD_OUTPUT, Status.POLICY_ERROR)
"""Statuses that mean the policy itself failed (the node's error count)."""


@dataclass
class RobotInputs:
    """Latest inputs of one robot; ``*_time`` are seconds on the controller's clock."""

    scan_time: float | None = None
    pose: np.ndarray | None = None          # (3,) x, y, yaw in the map/odom frame
    velocity: np.ndarray | None = None      # (2,) v, w
    odom_time: float | None = None
    plan: np.ndarray | None = None          # (P, 2); None = none received, (0, 2) = no path
    goal: np.ndarray | None = None          # (2,)
    points: np.ndarray | None = None        # (K, 2) neighbours' closest points, world frame
    point_velocities: np.ndarray | None = None  # (K, 2) their velocities, world frame
    neighbours_time: float | None = None


class LocalNavigator:
    """Batched GIANT policy for ``n`` robots with the safety gating described above."""

    def __init__(self, n: int, policy: Policy, cfg: ObservationConfig, variant: str, *,
                 goal_tolerance: float, stale_timeout_s: float, use_neighbours: bool = True,
                 v_max: float | None = None, w_max: float | None = None) -> None:
        self.n, self.policy, self.cfg, self.variant = n, policy, cfg, variant
        self.names = input_names(variant)
        self.goal_tolerance = float(goal_tolerance)
        self.stale_timeout = float(stale_timeout_s)
        self.needs_graph = "nodes" in self.names
        self.use_neighbours = use_neighbours and self.needs_graph
        self.v_max = cfg.v_max if v_max is None else float(v_max)
        self.w_max = cfg.w_max if w_max is None else float(w_max)
        self.resampler = ScanResampler(cfg)
        self.history = ScanHistory(n, cfg)
        self.robots = [RobotInputs() for _ in range(n)]
        self.counts: Counter[Status] = Counter()

    # ---------------------------------------------------------------- inputs
    def set_scan(self, i: int, ranges: np.ndarray, angle_min: float, angle_increment: float,
                 range_min: float, range_max: float, t: float) -> None:
        """Resample a scan into robot ``i``'s history (ValueError for an impossible scan)."""
        frame = self.resampler(ranges, angle_min, angle_increment, range_min, range_max)
        self.history.push(frame, i)
        self.robots[i].scan_time = t

    def set_odom(self, i: int, pose: Sequence[float], velocity: Sequence[float],
                 t: float) -> None:
        """Pose (x, y, yaw) and own velocity (v, w); ValueError if not finite."""
        pose_a = np.asarray(pose, dtype=np.float64).reshape(3)
        vel_a = np.asarray(velocity, dtype=np.float64).reshape(2)
        if not (np.all(np.isfinite(pose_a)) and np.all(np.isfinite(vel_a))):
            raise ValueError(f"odometry must be finite, got pose {pose_a}, velocity {vel_a}")
        r = self.robots[i]
        r.pose, r.velocity, r.odom_time = pose_a, vel_a, t

    def set_plan(self, i: int, points: np.ndarray) -> None:
        """Global path (P, 2) in the map frame; an empty path means 'no valid plan'."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if not np.all(np.isfinite(pts)):
            raise ValueError("plan: poses must be finite")
        self.robots[i].plan = pts

    def set_goal(self, i: int, goal: Sequence[float]) -> None:
        """Final goal (x, y) in the map frame."""
        g = np.asarray(goal, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(g)):
            raise ValueError(f"goal must be finite, got {g}")
        self.robots[i].goal = g

    def set_neighbours(self, i: int, points: np.ndarray, velocities: np.ndarray,
                       t: float) -> None:
        """Dynamic neighbours of robot ``i``: closest points and velocities (K, 2), world."""
        r = self.robots[i]
        r.points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        r.point_velocities = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
        r.neighbours_time = t

    # ---------------------------------------------------------------- gating
    def _stale(self, t: float | None, now: float) -> bool:
        return t is None or abs(now - t) > self.stale_timeout

    def readiness(self, i: int, now: float) -> Status:
        """OK if robot ``i`` may drive now, else the reason it must stand still."""
        r = self.robots[i]
        if r.scan_time is None:
            return Status.NO_SCAN
        if self._stale(r.scan_time, now):
            return Status.STALE_SCAN
        if r.odom_time is None:
            return Status.NO_ODOM
        if self._stale(r.odom_time, now):
            return Status.STALE_ODOM
        if r.goal is None:
            return Status.NO_GOAL
        if r.plan is None:
            return Status.NO_PLAN
        if len(r.plan) == 0:
            return Status.EMPTY_PLAN
        if math.hypot(*(r.goal - r.pose[:2])) <= self.goal_tolerance:
            return Status.AT_GOAL
        if self.use_neighbours:
            if r.neighbours_time is None:
                return Status.NO_NEIGHBOURS
            if self._stale(r.neighbours_time, now):
                return Status.STALE_NEIGHBOURS
        return Status.OK

    # ---------------------------------------------------------------- policy
    def observe(self, robots: Sequence[int]) -> tuple[dict[str, np.ndarray], RunningTarget]:
        """The batched observation of ``robots`` (all must be ready)."""
        idx = np.asarray(robots, dtype=np.int64)
        rs = [self.robots[i] for i in idx]
        poses = np.stack([r.pose for r in rs])
        lengths = np.array([len(r.plan) for r in rs])
        paths = np.zeros((len(rs), int(lengths.max()), 2))
        for j, r in enumerate(rs):
            paths[j, :len(r.plan)] = r.plan
        target = running_target(paths, poses, self.cfg.horizon, lengths)
        graph = None
        if self.needs_graph:
            counts = [0 if not self.use_neighbours or r.points is None else len(r.points)
                      for r in rs]
            k = max(counts, default=0)
            pts = np.zeros((len(rs), k, 2))
            vel = np.zeros((len(rs), k, 2))
            valid = np.zeros((len(rs), k), bool)
            for j, (r, c) in enumerate(zip(rs, counts, strict=True)):
                if c:
                    pts[j, :c], vel[j, :c], valid[j, :c] = r.points, r.point_velocities, True
            full = neighbour_graph(pts, vel, poses, self.cfg, valid, pad_to=max(k, 1))
            pad = runtime_pad(full.counts, self.cfg)   # real nodes come first: drop the rest
            graph = NeighbourGraph(full.nodes[:, :pad], full.mask[:, :pad], full.counts)
        obs = build_observation(self.cfg, self.variant, self.history.frames[idx], poses,
                                np.stack([r.velocity for r in rs]),
                                np.stack([r.goal for r in rs]), target, graph)
        return obs, target

    def step(self, robots: Sequence[int], now: float) -> tuple[np.ndarray, list[Status]]:
        """Commands (m, 2) (v m/s, w rad/s) and statuses for ``robots``; one policy call."""
        robots = list(robots)
        cmds = np.zeros((len(robots), 2))
        status = [self.readiness(i, now) for i in robots]
        ready = [j for j, s in enumerate(status) if s is Status.OK]
        if ready:
            try:
                obs, _ = self.observe([robots[j] for j in ready])
                actions = np.asarray(self.policy(obs), dtype=np.float64).reshape(len(ready), 2)
            except Exception:  # never let a policy failure take the robots with it
                for j in ready:
                    status[j] = Status.POLICY_ERROR
            else:
                good = np.all(np.isfinite(actions), axis=1)
                cmd = action_to_command(np.nan_to_num(actions), self.cfg)
                cmd[:, 0] = np.clip(cmd[:, 0], 0.0, self.v_max)
                cmd[:, 1] = np.clip(cmd[:, 1], -self.w_max, self.w_max)
                for row, j in enumerate(ready):
                    if good[row]:
                        cmds[j] = cmd[row]
                    else:
                        status[j] = Status.BAD_OUTPUT
        self.counts.update(status)
        return cmds, status

    @property
    def errors(self) -> int:
        """Policy failures so far (NaN outputs and exceptions)."""
        return sum(self.counts[s] for s in ERRORS)

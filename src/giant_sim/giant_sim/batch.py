"""Many worlds stepped together in numpy, for training and for throughput.

Stepping 64 pymunk spaces one after another costs Python overhead per robot and substep;
training needs tens of thousands of robot-steps per second, so this module runs the same
model as ``World`` on padded arrays (W worlds x N robots). It shares ``World``'s kinematics
(``kinematics.integrate``) and LiDAR (``lidar.scan``) code and replaces pymunk's contact
detection with the equivalent closed-form tests (disc-disc, disc-segment distances), so
scans and motion match ``World`` to floating-point rounding until the first contact and the
events match exactly (tests/test_sim_batch.py checks this).
"""

from __future__ import annotations

import numpy as np
from giant_common.kinematics import clamp_commands, integrate, world_velocity
from giant_common.robot import SharedParams, shared_params

from giant_sim import lidar
from giant_sim.noise import NoiseModel
from giant_sim.params import sim_params
from giant_sim.scenarios import Scenario
from giant_sim.world import ACTIVE, ARRIVED, COLLIDED

FAR = 1e6  # padded robots live far away and are masked out everywhere


def _pad(arrays: list[np.ndarray], width: int, fill: float, capacity: int = 0
         ) -> tuple[np.ndarray, np.ndarray]:
    """Stack (k_i, width) arrays into (len, max(k, capacity), width) plus a validity mask."""
    k = max([len(a) for a in arrays] + [1, capacity])
    out = np.full((len(arrays), k, width), fill)
    mask = np.zeros((len(arrays), k), dtype=bool)
    for i, a in enumerate(arrays):
        out[i, :len(a)] = a
        mask[i, :len(a)] = True
    return out, mask


class BatchWorld:
    """W independent worlds with up to N robots each, stepped in lockstep."""

    def __init__(self, scenarios: list[Scenario], *, seed: int = 0, noise: bool = False,
                 params: SharedParams | None = None, substeps: int | None = None,
                 capacity: tuple[int, int, int] = (0, 0, 0)):
        """``capacity`` = (robots, segments, discs) to pad to at least, so that worlds can
        later be replaced one at a time by ``reset_world`` with other scenarios."""
        self.params = params or shared_params()
        self.capacity = capacity
        self.dt = self.params.robot.dt
        self.substeps = int(substeps or sim_params().substeps)
        self.noise = NoiseModel(self.params.noise, np.random.default_rng(seed), enabled=noise)
        self.load(scenarios)

    def load(self, scenarios: list[Scenario]) -> None:
        """(Re)start every world from the given scenarios."""
        self.scenarios = list(scenarios)
        self.W = len(scenarios)
        cn, cs, cd = self.capacity
        self.poses, self.exists = _pad([s.starts for s in scenarios], 3, FAR, cn)
        self.goals, _ = _pad([s.goals for s in scenarios], 2, FAR, cn)
        self.poses[~self.exists] = FAR
        self.N = self.poses.shape[1]
        self.segments, self.seg_mask = _pad([s.geometry.segments for s in scenarios], 4, FAR, cs)
        self.obstacles, self.obs_mask = _pad([s.geometry.discs for s in scenarios], 3, 1.0, cd)
        self.obstacles[~self.obs_mask] = [FAR, FAR, 1.0]
        self.radius = np.where(self.exists, self.params.robot.radius, 0.0)
        self.status = np.where(self.exists, ACTIVE, ARRIVED).astype(np.int8)
        self.event_time = np.full((self.W, self.N), np.nan)
        self.velocities = np.zeros((self.W, self.N, 2))
        self.steps = np.zeros(self.W, dtype=np.int64)

    def reset_world(self, k: int, sc: Scenario) -> None:
        """Restart world ``k`` from scenario ``sc`` (must fit the padded sizes)."""
        n, s, d = sc.n, len(sc.geometry.segments), len(sc.geometry.discs)
        if n > self.N or s > self.segments.shape[1] or d > self.obstacles.shape[1]:
            raise ValueError(f"scenario {sc.name} ({n} robots, {s} segments, {d} discs) does "
                             f"not fit the batch capacity ({self.N}, {self.segments.shape[1]}, "
                             f"{self.obstacles.shape[1]})")
        self.scenarios[k] = sc
        self.exists[k] = np.arange(self.N) < n
        self.poses[k] = FAR
        self.poses[k, :n] = sc.starts
        self.goals[k] = FAR
        self.goals[k, :n] = sc.goals
        self.segments[k] = FAR
        self.segments[k, :s] = sc.geometry.segments
        self.seg_mask[k] = np.arange(self.segments.shape[1]) < s
        self.obstacles[k] = [FAR, FAR, 1.0]
        self.obstacles[k, :d] = sc.geometry.discs
        self.obs_mask[k] = np.arange(self.obstacles.shape[1]) < d
        self.radius[k] = np.where(self.exists[k], self.params.robot.radius, 0.0)
        self.status[k] = np.where(self.exists[k], ACTIVE, ARRIVED)
        self.event_time[k] = np.nan
        self.velocities[k] = 0.0
        self.steps[k] = 0

    @property
    def time(self) -> np.ndarray:
        return self.steps * self.dt

    @property
    def active(self) -> np.ndarray:
        return (self.status == ACTIVE) & self.exists

    @property
    def world_velocities(self) -> np.ndarray:
        return world_velocity(self.poses, self.velocities[..., 0])

    def _contacts(self, active: np.ndarray) -> np.ndarray:
        """(W, N) robots that touch anything, among the active ones.

        Only the active robots are tested (most slots are empty or finished), against every
        robot, round obstacle and wall segment of their world; distances are compared
        squared, which decides the same as comparing them (all are non-negative)."""
        hit = np.zeros(active.shape, dtype=bool)
        wi, ri = np.nonzero(active)
        if len(wi) == 0:
            return hit
        p = self.poses[..., :2]
        q = p[wi, ri]                                    # (A, 2) the tested robots
        r = self.radius[wi, ri]                          # (A,)
        rr = r[:, None] + self.radius[wi]                # (A, N)
        d2 = np.sum((q[:, None, :] - p[wi]) ** 2, axis=-1)
        touch = (d2 < rr * rr) & self.exists[wi]
        touch[np.arange(len(wi)), ri] = False
        h = np.any(touch, axis=1)
        if self.obstacles.shape[1]:
            ob = self.obstacles[wi]                      # (A, M, 3)
            do2 = np.sum((q[:, None, :] - ob[..., :2]) ** 2, axis=-1)
            ro = r[:, None] + ob[..., 2]
            h |= np.any((do2 < ro * ro) & self.obs_mask[wi], axis=1)
        if self.segments.shape[1]:
            seg = self.segments[wi]                      # (A, S, 4)
            a = seg[..., :2]
            e = seg[..., 2:] - a
            ap = q[:, None, :] - a
            ee = np.sum(e * e, axis=-1)
            t = np.clip(np.sum(ap * e, axis=-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
            ds2 = np.sum((ap - t[..., None] * e) ** 2, axis=-1)
            h |= np.any((ds2 < (r * r)[:, None]) & self.seg_mask[wi], axis=1)
        hit[wi, ri] = h
        return hit

    def static_clearance(self) -> np.ndarray:
        """(W, N) each robot's surface distance to the nearest wall segment or round
        obstacle of its world (inf where there is none; padded slots inf)."""
        gap = np.full((self.W, self.N), np.inf)
        wi, ri = np.nonzero(self.exists)
        if len(wi) == 0:
            return gap
        q = self.poses[wi, ri, :2]                       # (A, 2)
        d = np.full(len(wi), np.inf)
        if self.obstacles.shape[1]:
            ob = self.obstacles[wi]
            do = np.hypot(*(q[:, None, :] - ob[..., :2]).transpose(2, 0, 1)) - ob[..., 2]
            d = np.minimum(d, np.where(self.obs_mask[wi], do, np.inf).min(axis=1))
        if self.segments.shape[1]:
            seg = self.segments[wi]
            a = seg[..., :2]
            e = seg[..., 2:] - a
            ap = q[:, None, :] - a
            ee = np.sum(e * e, axis=-1)
            t = np.clip(np.sum(ap * e, axis=-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
            ds = np.hypot(*(ap - t[..., None] * e).transpose(2, 0, 1))
            d = np.minimum(d, np.where(self.seg_mask[wi], ds, np.inf).min(axis=1))
        gap[wi, ri] = d - self.radius[wi, ri]
        return gap

    def step(self, cmds: np.ndarray) -> None:
        """Advance every world by one control period with commands (W, N, 2)."""
        c = np.nan_to_num(np.asarray(cmds, dtype=float).reshape(self.W, self.N, 2),
                          nan=0.0, posinf=0.0, neginf=0.0)
        c = clamp_commands(c, self.params.robot)
        active = self.active
        c[~active] = 0.0
        h = self.dt / self.substeps
        tol = self.params.episode.goal_tolerance
        t0 = self.time
        for s in range(self.substeps):
            new = integrate(self.poses, c[..., 0], c[..., 1], h)
            self.poses = np.where(active[..., None], new, self.poses)
            t = (t0 + (s + 1) * h)[:, None]
            hit = self._contacts(active)
            self.status[hit] = COLLIDED
            self.event_time = np.where(hit, t, self.event_time)
            near = np.linalg.norm(self.poses[..., :2] - self.goals, axis=-1) <= tol
            arrived = active & ~hit & near
            self.status[arrived] = ARRIVED
            self.event_time = np.where(arrived, t, self.event_time)
            active = self.active
            c[~active] = 0.0
        self.velocities = c
        self.steps += 1

    def scan(self, worlds: np.ndarray | None = None, robot_hits: bool = False
             ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """True ranges (W, N, beams) for every robot (padded robots read max range).

        ``worlds`` restricts the scan to those world indices (then (len(worlds), N, beams)).
        ``robot_hits``: also return (W, N, N) how many of robot i's beams return from robot j
        (``lidar.scan``'s ``disc_hits``; 0 for padded slots): the robots each one can see.
        """
        w = slice(None) if worlds is None else np.asarray(worlds)
        poses, exists = self.poses[w], self.exists[w]
        discs = np.concatenate([np.concatenate([poses[..., :2], self.radius[w][..., None]],
                                               axis=-1), self.obstacles[w]], axis=1)
        mask = np.concatenate([exists, self.obs_mask[w]], axis=1)
        self_index = np.broadcast_to(np.arange(self.N), exists.shape)
        res = lidar.scan(poses, self.params.lidar, discs=discs, disc_mask=mask,
                         self_index=self_index, segments=self.segments[w],
                         seg_mask=self.seg_mask[w], disc_hits=robot_hits)
        out, hits = res if robot_hits else (res, None)
        out[~exists] = self.params.lidar.range_max
        if not robot_hits:
            return out
        hits = hits[:, :, :self.N].copy()
        hits[~exists] = 0
        return out, hits

    def observe_scans(self, worlds: np.ndarray | None = None, robot_hits: bool = False
                      ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Scans with the paper's LiDAR noise (when enabled); ``robot_hits`` as ``scan``'s
        (counted on the true ranges)."""
        if not robot_hits:
            return self.noise.lidar(self.scan(worlds), self.params.lidar.range_max)
        ranges, hits = self.scan(worlds, robot_hits=True)
        return self.noise.lidar(ranges, self.params.lidar.range_max), hits

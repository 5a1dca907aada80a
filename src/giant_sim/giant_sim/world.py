"""The multi-robot world: differential-drive disc robots, static geometry, pymunk contacts.

Motion is the exact unicycle arc (``kinematics.integrate``) evaluated at every physics
substep; pymunk detects contacts at those poses (robot-robot and robot-static). A robot that
touches anything is marked COLLIDED and one whose centre comes within the goal tolerance
ARRIVED; either way it is frozen where it is, as in the paper's evaluation, and stays an
obstacle for the others. Contacts are detected, not resolved: the paper counts the first
touch as a failure, so pushing bodies apart would only hide it.

A loaded map's obstacle regions are filled: their outline segments give the contacts, and a
robot whose centre is in an obstacle cell (only possible if it was put there: it cannot get
in without touching the outline) is COLLIDED as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymunk
from giant_common.kinematics import clamp_commands, integrate, world_velocity
from giant_common.lidar_mount import LidarMount, sensor_poses
from giant_common.robot import LidarParams, SharedParams, shared_params

from giant_sim import lidar
from giant_sim.noise import NoiseModel
from giant_sim.occupancy import MapGeometry
from giant_sim.params import sim_params
from giant_sim.scenarios import Scenario

ACTIVE, ARRIVED, COLLIDED = 0, 1, 2
STATUS_NAMES = {ACTIVE: "active", ARRIVED: "arrived", COLLIDED: "collided"}
_ROBOT, _STATIC = 1, 2


@dataclass
class Observation:
    """What the robots perceive (noisy when the world's noise is on)."""

    scans: np.ndarray       # (N, beams) ranges, range_max where no return
    poses: np.ndarray       # (N, 3) x, y, heading
    velocities: np.ndarray  # (N, 2) v, w
    time: float


class World:
    """A scenario brought to life; step it with (v, w) commands for every robot."""

    def __init__(self, scenario: Scenario, *, seed: int = 0, noise: bool = False,
                 params: SharedParams | None = None, substeps: int | None = None,
                 lidar_params: LidarParams | list[LidarParams] | None = None):
        self.params = params or shared_params()
        self.scenario = scenario
        self.n = scenario.n
        self.dt = self.params.robot.dt
        self.substeps = int(substeps or sim_params().substeps)
        self.radius = np.full(self.n, self.params.robot.radius)
        self.goals = np.asarray(scenario.goals, dtype=float).copy()
        self.poses = np.asarray(scenario.starts, dtype=float).copy()
        self.velocities = np.zeros((self.n, 2))
        self.status = np.full(self.n, ACTIVE, dtype=np.int8)
        self.event_time = np.full(self.n, np.nan)
        self.collided_with: list[str | None] = [None] * self.n
        self.time = 0.0
        self.steps = 0
        self.rejected_commands = 0
        self.noise = NoiseModel(self.params.noise, np.random.default_rng(seed), enabled=noise)
        specs = lidar_params if lidar_params is not None else self.params.lidar
        self.lidar_specs = specs if isinstance(specs, list) else [specs] * self.n
        if len(self.lidar_specs) != self.n:
            raise ValueError(f"{len(self.lidar_specs)} LiDAR specs for {self.n} robots")
        self._segments = scenario.geometry.segments[None]
        self._obstacles = scenario.geometry.discs
        geom = scenario.geometry
        self._filled = geom if isinstance(geom, MapGeometry) and geom.grid is not None else None
        self._build_space()

    # ------------------------------------------------------------------ physics
    def _build_space(self) -> None:
        self.space = pymunk.Space()
        self.space.collision_slop = 1e-6
        static = self.space.static_body
        shapes: list[pymunk.Shape] = []
        for x1, y1, x2, y2 in self.scenario.geometry.segments:
            shapes.append(pymunk.Segment(static, (x1, y1), (x2, y2), 0.0))
        for x, y, r in self._obstacles:
            shapes.append(pymunk.Circle(static, r, offset=(x, y)))
        for s in shapes:
            s.collision_type = _STATIC
        self.space.add(*shapes)
        self.bodies: list[pymunk.Body] = []
        self._shape_robot: dict[pymunk.Shape, int] = {}
        for i in range(self.n):
            b = pymunk.Body(1.0, float("inf"))
            b.position = tuple(self.poses[i, :2])
            c = pymunk.Circle(b, float(self.radius[i]))
            c.collision_type = _ROBOT
            self.space.add(b, c)
            self.bodies.append(b)
            self._shape_robot[c] = i
        self._contacts: list[tuple[int, int]] = []  # (robot, other robot or -1 for static)
        self.space.on_collision(_ROBOT, _ROBOT, begin=self._on_robot_robot)
        self.space.on_collision(_ROBOT, _STATIC, begin=self._on_robot_static)

    def _on_robot_robot(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        a, b = arb.shapes
        self._contacts.append((self._shape_robot[a], self._shape_robot[b]))
        arb.process_collision = False

    def _on_robot_static(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        a, _ = arb.shapes
        self._contacts.append((self._shape_robot[a], -1))
        arb.process_collision = False

    # ------------------------------------------------------------------ stepping
    @property
    def active(self) -> np.ndarray:
        return self.status == ACTIVE

    @property
    def done(self) -> bool:
        """True once no robot is active."""
        return not bool(np.any(self.status == ACTIVE))

    @property
    def world_velocities(self) -> np.ndarray:
        """(N, 2) linear velocity in the world frame."""
        return world_velocity(self.poses, self.velocities[:, 0])

    def step(self, cmds: np.ndarray) -> None:
        """Advance one control period with commands (N, 2) = (v, w).

        Non-finite commands stop that robot (and are counted); others are clamped to limits.
        """
        c = np.asarray(cmds, dtype=float).reshape(self.n, 2).copy()
        bad = ~np.all(np.isfinite(c), axis=1)
        if np.any(bad):
            self.rejected_commands += int(bad.sum())
            c[bad] = 0.0
        c = clamp_commands(c, self.params.robot)
        active = self.active
        c[~active] = 0.0
        h = self.dt / self.substeps
        tol = self.params.episode.goal_tolerance
        t0 = self.time
        for s in range(self.substeps):
            idx = np.nonzero(active)[0]
            if len(idx) == 0:
                break
            new = integrate(self.poses[idx], c[idx, 0], c[idx, 1], h)
            for k, i in enumerate(idx):
                self.bodies[i].position = (new[k, 0], new[k, 1])
            self.poses[idx] = new
            self._contacts.clear()
            self.space.step(h)
            t = t0 + (s + 1) * h
            if self._filled is not None:
                self._contacts += [(int(i), -1) for i in
                                   idx[self._filled.inside_obstacle(new[:, :2])]]
            for i, j in self._contacts:
                for r, other in ((i, j), (j, i)):
                    if r >= 0 and self.status[r] == ACTIVE:
                        self.status[r] = COLLIDED
                        self.event_time[r] = t
                        self.collided_with[r] = "static" if other < 0 else f"robot_{other}"
            still = self.status[idx] == ACTIVE
            near = np.linalg.norm(self.poses[idx, :2] - self.goals[idx], axis=1) <= tol
            arrived = idx[still & near]
            self.status[arrived] = ARRIVED
            self.event_time[arrived] = t
            active = self.active
        c[~active] = 0.0
        self.velocities = c
        self.steps += 1
        self.time = self.steps * self.dt

    # ------------------------------------------------------------------ sensing
    def scan(self) -> np.ndarray:
        """True LiDAR ranges of every robot, (N, beams) (all robots must share one spec)."""
        return self.scan_robots(np.arange(self.n))

    def scan_robots(self, idx: np.ndarray) -> np.ndarray:
        """True ranges (len(idx), beams) for robots ``idx`` sharing one LiDAR spec."""
        idx = np.asarray(idx)
        spec = self.lidar_specs[int(idx[0])] if len(idx) else self.params.lidar
        if any(self.lidar_specs[int(i)] != spec for i in idx):
            raise ValueError("robots with different LiDAR specs must be scanned separately")
        discs = np.vstack([np.column_stack([self.poses[:, :2], self.radius]), self._obstacles])
        origins = sensor_poses(self.poses[idx], LidarMount.of(spec))  # the mounted LiDAR
        return lidar.scan(origins[None], spec, discs=discs[None],
                          self_index=idx[None], segments=self._segments)[0]

    def observe(self, active_only: bool = False) -> Observation:
        """Scans, poses and velocities as the robots perceive them (noise if enabled).

        ``active_only``: trace only the active robots' beams; an arrived or collided robot
        (frozen for the rest of the episode) gets a scan with no return. The noise is drawn
        for every robot all the same, so the active robots' scans, and everything after,
        are what they would be otherwise. For evaluation, where a frozen robot's sensing is
        never used; a running stack keeps sensing at the goal.
        """
        spec = self.lidar_specs[0]
        if active_only:
            idx = np.flatnonzero(self.active)
            true = np.full((self.n, spec.beams), spec.range_max)
            if len(idx):
                true[idx] = self.scan_robots(idx)
        else:
            true = self.scan()
        scans = self.noise.lidar(true, spec.range_max)
        poses = self.poses.copy()
        poses[:, :2] = self.noise.position(poses[:, :2])
        return Observation(scans, poses, self.noise.velocity(self.velocities), self.time)

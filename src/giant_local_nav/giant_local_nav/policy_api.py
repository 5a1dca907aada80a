"""The interface between a local navigation policy and whatever runs it (harness, node, tests).

A policy drives N robots at once. At the start of an episode it gets an ``EpisodeContext``
(the static world and the robot's limits); at every control step it gets a ``StepInput``
(what each robot observes, in the world frame) and returns one (v, w) command per robot.
Everything is plain numpy so a user's own controller needs nothing but this module: no rclpy,
no torch. The evaluation harness builds a ``StepInput`` from the simulator, the planner and
the tracker (or ground truth); the baselines in ``giant_experiments.baselines`` implement
``Policy``.

Why world frame and batched: the baselines reason about other robots and walls in a common
frame (ORCA, GA3C-CADRL's ego frame is derived per robot), the learned policy converts to the
robot frame itself, and one call for all robots lets a policy batch its network evaluation.

Contract for ``act`` (checked by ``finalize_commands``, which every policy should end with):
the result is a finite (N, 2) array within ``[v_min, v_max] x [-w_max, w_max]``; inactive
robots get (0, 0); a robot whose own input is unusable (non-finite pose, no path, NaN in its
neighbours) gets (0, 0) too -- an unsafe situation stops the robot, it never guesses.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Protocol, TypeVar, runtime_checkable

import numpy as np
from giant_common.geometry import StaticGeometry
from giant_common.robot import LidarParams, RobotParams, SharedParams, shared_params

from giant_local_nav.observation import disc_closest_points, other_indices
from giant_local_nav.observation import running_targets as running_targets  # StepInput.targets

_P = TypeVar("_P", RobotParams, LidarParams)

NEIGHBOUR_FIELDS = ("x", "y", "vx", "vy")
"""Columns of every ``StepInput.neighbours`` array (world frame, m and m/s): (x, y) is the
point of the other body CLOSEST to the observing robot -- what a LiDAR tracker can report
(``tracked_clusters``), and ground truth is given the same way -- and (vx, vy) its velocity.
A method that reasons about disc centres recovers them with ``neighbour_centres``."""


@dataclass(frozen=True)
class EpisodeContext:
    """What a policy may know before the first step of an episode.

    ``geometry`` is the scenario's static world (walls as segments, round obstacles as discs);
    a policy that should only use its sensors simply ignores it. ``robot`` holds the radius,
    the command limits and the control period ``dt`` (from ``config/robot.yaml``).
    """

    geometry: StaticGeometry
    n_robots: int
    robot: RobotParams
    lidar: LidarParams
    goal_tolerance: float
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_robots < 1:
            raise ValueError(f"n_robots must be >= 1, got {self.n_robots}")

    @classmethod
    def from_params(cls, geometry: StaticGeometry, n_robots: int,
                    params: SharedParams | None = None, seed: int = 0,
                    robot: RobotParams | None = None) -> EpisodeContext:
        """A context with the shared robot, LiDAR and episode constants of ``robot.yaml``
        (``robot`` replaces the robot's, e.g. ``robot_params_for(policy, ...)``)."""
        p = params or shared_params()
        return cls(geometry, int(n_robots), robot or p.robot, p.lidar, p.episode.goal_tolerance,
                   seed)

    @property
    def radius(self) -> float:
        return self.robot.radius

    @property
    def dt(self) -> float:
        return self.robot.dt


@dataclass
class StepInput:
    """Everything the N robots observe at one control step, world frame, SI units.

    scans: (N, beams) noisy LiDAR ranges (range_max where nothing returns).
    poses: (N, 3) x, y, heading as observed (noisy in evaluation).
    velocities: (N, 2) v, w as observed.
    goals: (N, 2) final goals.
    paths: N arrays (K_i, 2) of global-path points from the robot towards its goal; an empty
        array means "no valid plan" and the robot must stop.
    targets: (N, 2) running target on each path (nearest point index + H, clamped to the end;
        ``running_targets``); NaN where the path is empty.
    neighbours: N arrays (M_i, 4) [x, y, vx, vy] of the OTHER robots (or dynamic obstacles)
        as robot i perceives them (ground truth plus the paper's noise, or tracker output);
        (x, y) is the closest point of the other body, see ``NEIGHBOUR_FIELDS``.
    active: (N,) bool, False for robots that arrived or collided (they must get (0, 0)).
    time: seconds since the episode started.
    """

    scans: np.ndarray
    poses: np.ndarray
    velocities: np.ndarray
    goals: np.ndarray
    paths: list[np.ndarray]
    targets: np.ndarray
    neighbours: list[np.ndarray]
    active: np.ndarray
    time: float = 0.0
    extras: dict = field(default_factory=dict)
    """Free-form additional inputs (e.g. tracker ids) for policies that want them."""

    @property
    def n(self) -> int:
        return len(self.poses)

    def validate(self) -> StepInput:
        """Check shapes (not values: NaNs are a per-robot matter); ValueError names the field.

        Returns self so that ``step.validate()`` can be used inline.
        """
        n = len(np.asarray(self.poses))
        expect = {"poses": (n, 3), "velocities": (n, 2), "goals": (n, 2), "targets": (n, 2),
                  "active": (n,)}
        for name, shape in expect.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ValueError(f"StepInput.{name} must have shape {shape}, got {got}")
        if np.ndim(self.scans) != 2 or np.shape(self.scans)[0] != n:
            raise ValueError(f"StepInput.scans must have shape ({n}, beams), got "
                             f"{np.shape(self.scans)}")
        for name, rows, cols in (("paths", self.paths, 2), ("neighbours", self.neighbours, 4)):
            if len(rows) != n:
                raise ValueError(f"StepInput.{name} must hold {n} arrays, got {len(rows)}")
            for i, a in enumerate(rows):
                if np.ndim(a) != 2 or np.shape(a)[1] != cols:
                    raise ValueError(f"StepInput.{name}[{i}] must have shape (K, {cols}), got "
                                     f"{np.shape(a)}")
        return self


@runtime_checkable
class Policy(Protocol):
    """A local navigation policy for N robots: ``reset`` once per episode, ``act`` every step.

    ``act`` returns (N, 2) commands (v, w) within the robot's limits; see the module
    docstring for the contract. A policy may keep per-robot state between steps (last
    command, LSTM state, ...); ``reset`` clears it.

    Optional attribute ``robot_overrides`` (dict of ``RobotParams`` fields): limits the
    method is evaluated with instead of robot.yaml's (the paper lets GA3C-CADRL turn at
    5.23 rad/s). Optional attribute ``lidar_overrides`` (dict of ``LidarParams`` fields): the
    LiDAR the method's robots carry instead of robot.yaml's (DRL-Nav's own front 180-degree,
    512-beam, 4 m scanner, as in its paper). Whoever runs the policy builds the world and the
    context with ``params_for(policy, params)`` (or ``robot_params_for`` alone).
    Optional attribute ``uses_neighbours`` (bool, default True): False tells a runner that
    ``StepInput.neighbours`` is ignored, so it may skip computing them (the evaluation
    harness then runs no trackers and passes empty lists). Optional attribute ``halted``
    ((N,) bool, set by ``act``): robots the method stopped on purpose this step (no plan, a
    missing input, at the goal); the safety layer (``safety.SafePolicy``) leaves them
    stopped instead of treating them as blocked.
    """

    name: str

    def reset(self, context: EpisodeContext) -> None: ...

    def act(self, step: StepInput) -> np.ndarray: ...


def _overridden(policy: object, attribute: str, params: _P) -> _P:
    """``params`` (a dataclass) with the policy's ``attribute`` dict applied."""
    overrides = dict(getattr(policy, attribute, None) or {})
    known = {f.name for f in fields(params)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"{type(policy).__name__}.{attribute}: unknown fields {unknown}; "
                         f"accepted: {sorted(known)}")
    return replace(params, **overrides) if overrides else params


def robot_params_for(policy: object, robot: RobotParams) -> RobotParams:
    """``robot`` with the policy's ``robot_overrides`` applied (unchanged if it has none);
    ValueError names an unknown field."""
    return _overridden(policy, "robot_overrides", robot)


def lidar_params_for(policy: object, lidar: LidarParams) -> LidarParams:
    """``lidar`` with the policy's ``lidar_overrides`` applied (unchanged if it has none);
    ValueError names an unknown field."""
    return _overridden(policy, "lidar_overrides", lidar)


def params_for(policy: object, params: SharedParams | None = None) -> SharedParams:
    """The shared parameters (robot.yaml's when None) with the policy's robot and LiDAR
    overrides: what the world and the ``EpisodeContext`` of this policy are built with."""
    p = params or shared_params()
    return replace(p, robot=robot_params_for(policy, p.robot),
                   lidar=lidar_params_for(policy, p.lidar))


def usable_robots(step: StepInput) -> np.ndarray:
    """(N,) bool: active robots whose own pose, velocity and target are finite and that have
    a path -- the robots a policy may move at all. Neighbour checks are the policy's own."""
    ok = np.asarray(step.active, dtype=bool).copy()
    ok &= np.all(np.isfinite(step.poses), axis=1)
    ok &= np.all(np.isfinite(step.velocities), axis=1)
    ok &= np.all(np.isfinite(step.targets), axis=1)
    ok &= np.array([len(p) > 0 for p in step.paths], dtype=bool)
    return ok


def finalize_commands(cmds: np.ndarray, step: StepInput, robot: RobotParams) -> np.ndarray:
    """The contract of ``act`` applied to raw commands: non-finite rows and robots that are
    not ``usable_robots`` become (0, 0), the rest is clamped to the limits."""
    c = np.array(cmds, dtype=float).reshape(step.n, 2)
    stop = ~np.all(np.isfinite(c), axis=1) | ~usable_robots(step)
    c[stop] = 0.0
    c[:, 0] = np.clip(c[:, 0], robot.v_min, robot.v_max)
    c[:, 1] = np.clip(c[:, 1], -robot.w_max, robot.w_max)
    return c


def straight_paths(starts: np.ndarray, goals: np.ndarray, spacing: float = 0.35
                   ) -> list[np.ndarray]:
    """Straight-line paths from each start to its goal with points ``spacing`` apart (start
    and goal included) -- a stand-in for A* in an open world (tests, demos)."""
    out = []
    for s, g in zip(np.asarray(starts, float)[:, :2], np.asarray(goals, float), strict=True):
        k = max(1, int(np.ceil(np.linalg.norm(g - s) / spacing)))
        t = np.linspace(0.0, 1.0, k + 1)[:, None]
        out.append(s + t * (g - s))
    return out


def neighbour_centres(neighbours: np.ndarray, position: np.ndarray, radius: float
                      ) -> np.ndarray:
    """(M, 4) neighbour rows with (x, y) moved from the closest point of each body to the
    centre of a disc of ``radius`` seen from ``position`` (the observer's position; or one
    observer position per row, (M, 2), to do several observers' neighbours at once)."""
    nb = np.array(neighbours, dtype=float).reshape(-1, 4)
    d = nb[:, :2] - np.asarray(position, dtype=float)[..., :2]
    dist = np.hypot(d[:, 0], d[:, 1])
    far = dist > 1e-9
    nb[far, :2] += radius * d[far] / dist[far, None]
    return nb


def perceived_neighbours(positions: np.ndarray, velocities: np.ndarray,
                         rng: np.random.Generator | None = None, position_noise: float = 0.0,
                         velocity_noise: float = 0.0, max_range: float = np.inf,
                         radius: float = 0.0) -> list[np.ndarray]:
    """Ground-truth neighbour lists, each observer with its own uniform noise draw.

    positions (N, 2) and world velocities (N, 2) of every robot (disc centres); robot i gets
    the (M_i, 4) rows of all j != i whose centre is within ``max_range``: the centre
    perturbed uniformly in +-position_noise (the velocity in +-velocity_noise; the paper's
    +-0.1 m, +-0.1 m/s), then moved ``radius`` towards robot i's true position, i.e. the
    closest point of a disc body (``NEIGHBOUR_FIELDS``; radius 0 gives centres). Without
    noise and range these are ``observation.disc_neighbours``'s rows.
    """
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    vel = np.asarray(velocities, dtype=float).reshape(-1, 2)
    out = []
    for i, others in enumerate(other_indices(len(pos))):
        others = others[np.linalg.norm(pos[others] - pos[i], axis=1) <= max_range]
        rows = np.hstack([pos[others], vel[others]])
        if rng is not None and len(rows):
            if position_noise > 0:
                rows[:, :2] += rng.uniform(-position_noise, position_noise, (len(rows), 2))
            if velocity_noise > 0:
                rows[:, 2:] += rng.uniform(-velocity_noise, velocity_noise, (len(rows), 2))
        if radius > 0 and len(rows):
            rows[:, :2] = disc_closest_points(rows[:, :2], pos[i], radius)
        out.append(rows)
    return out

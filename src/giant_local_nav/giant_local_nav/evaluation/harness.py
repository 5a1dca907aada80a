"""One evaluation episode, in-process, through the same cores the ROS nodes use.

The simulator core (``giant_sim.world.World``) with the paper's noise, a global A* path per
robot from ``giant_planner``, neighbours either from each robot's own LiDAR tracker
(``giant_tracker``, as on a real robot) or from ground truth with the paper's noise, and a
``policy_api.Policy`` producing the commands. Seeds make every episode reproducible: the
layout, the noise and the policy's own randomness all derive from ``spec.seed``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from giant_planner.errors import PlanningError
from giant_planner.grid import OccupancyMap
from giant_planner.planner import GlobalPlanner
from giant_sim.occupancy import occupancy_grid
from giant_sim.params import shared_params
from giant_sim.scenarios import Scenario, load_scenario
from giant_sim.world import ACTIVE, World

from ..observation import disc_neighbours, running_target
from ..policy_api import EpisodeContext, Policy, StepInput, robot_params_for
from .metrics import RobotRecord, aggregate, robot_records

NEIGHBOUR_SOURCES = ("tracker", "truth")
NOISE_MODES = ("paper", "none")


@dataclass(frozen=True)
class EpisodeSpec:
    """Which episode to run."""

    scenario: str
    agents: int | None = None
    seed: int = 0
    neighbours: str = "tracker"
    noise: str = "paper"
    max_time_s: float | None = None

    def __post_init__(self) -> None:
        if self.neighbours not in NEIGHBOUR_SOURCES:
            raise ValueError(f"neighbours '{self.neighbours}' invalid; accepted: "
                             f"{list(NEIGHBOUR_SOURCES)}")
        if self.noise not in NOISE_MODES:
            raise ValueError(f"noise '{self.noise}' invalid; accepted: {list(NOISE_MODES)}")


@dataclass
class EpisodeResult:
    spec: EpisodeSpec
    method: str
    records: list[RobotRecord]
    summary: dict
    wall_s: float
    trajectory: np.ndarray | None = None     # (T+1, N, 3) when recorded
    statuses: np.ndarray | None = None       # (T+1, N)
    scenario: Scenario | None = None
    paths: list[np.ndarray] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"method": self.method, **asdict(self.spec), **self.summary,
                "wall_s": round(self.wall_s, 3), "robots_detail": [r.to_dict() for r in
                                                                   self.records]}


def plan_paths(sc: Scenario, planner: GlobalPlanner | None = None
               ) -> tuple[list[np.ndarray], np.ndarray]:
    """A* path per robot on the scenario's 0.05 m occupancy grid, and each path's length.

    A robot without a valid plan gets an empty path (it will stop) and the straight-line
    distance as its reference length.
    """
    planner = planner or GlobalPlanner()
    gm = occupancy_grid(sc.geometry, 0.05)
    h, w = gm.shape
    planner.set_map(OccupancyMap.from_flat(gm.data.ravel(), w, h, gm.resolution, *gm.origin))
    paths, lengths = [], np.zeros(sc.n)
    for i in range(sc.n):
        try:
            plan = planner.plan(tuple(sc.starts[i, :2]), tuple(sc.goals[i]))
            paths.append(plan.points)
            lengths[i] = np.linalg.norm(sc.starts[i, :2] - plan.points[0]) + plan.length
        except PlanningError:
            paths.append(np.zeros((0, 2)))
            lengths[i] = float(np.linalg.norm(sc.goals[i] - sc.starts[i, :2]))
    return paths, lengths


class TrackerNeighbours:
    """One ``giant_tracker.Tracker`` per robot, fed the robot's noisy scan and odometry."""

    def __init__(self, sc: Scenario, world: World) -> None:
        from giant_sim.lidar import beam_layout
        from giant_tracker.scan import make_scan
        from giant_tracker.tracker import Tracker

        gm = occupancy_grid(sc.geometry, 0.05)
        self.trackers = [Tracker() for _ in range(sc.n)]
        for t in self.trackers:
            t.set_map(gm.data, gm.resolution, gm.origin)
        self.make_scan = make_scan
        spec = world.lidar_specs[0]
        self.a0, self.inc, _ = beam_layout(spec)
        self.rmin, self.rmax = spec.range_min, spec.range_max

    def __call__(self, t: float, scans: np.ndarray, poses: np.ndarray,
                 velocities: np.ndarray) -> list[np.ndarray]:
        out = []
        for i, tr in enumerate(self.trackers):
            ranges = np.where(scans[i] >= self.rmax, np.inf, scans[i])  # REP 117, as sim_node
            scan = self.make_scan(ranges, self.a0, self.inc, self.rmin, self.rmax)
            res = tr.step(t, scan, poses[i], velocities[i])
            out.append(np.array([[*k.point, *k.velocity] for k in res.tracks]).reshape(-1, 4))
        return out


def truth_neighbours(world: World, rng: np.random.Generator, noise: bool) -> list[np.ndarray]:
    """Every other robot (arrived and collided ones too: they are still there, at rest) as
    [closest point of its disc, velocity], with the paper's position/velocity noise."""
    p = world.params.noise
    pos = world.poses[:, :2].copy()
    vel = world.world_velocities.copy()
    if noise:
        pos += rng.uniform(-p.position_m, p.position_m, pos.shape)
        vel += rng.uniform(-p.velocity_mps, p.velocity_mps, vel.shape)
    pts, v, _ = disc_neighbours(pos[None], vel[None], world.params.robot.radius)
    # closest point relative to each observer's true position (its own sensor frame)
    return [np.column_stack([pts[0, i], v[0, i]]) for i in range(world.n)]


def run_episode(policy: Policy, spec: EpisodeSpec, record: bool = False,
                planner: GlobalPlanner | None = None) -> EpisodeResult:
    """Run one episode of ``policy`` and score it."""
    t_wall = time.perf_counter()
    sc = load_scenario(spec.scenario, agents=spec.agents, seed=spec.seed)
    noisy = spec.noise == "paper"
    # A policy may declare other robot limits (GA3C-CADRL turns at 5.23 rad/s, as in the paper).
    base = shared_params()
    params = replace(base, robot=robot_params_for(policy, base.robot))
    world = World(sc, seed=spec.seed, noise=noisy, params=params)
    limit = world.params.episode.max_time_s if spec.max_time_s is None else spec.max_time_s
    paths, lengths = plan_paths(sc, planner)
    horizon = world.params.episode.path_horizon
    rng = np.random.default_rng(spec.seed + 1_000_003)
    tracker = TrackerNeighbours(sc, world) if spec.neighbours == "tracker" else None
    policy.reset(EpisodeContext.from_params(sc.geometry, sc.n, world.params, seed=spec.seed))
    traj, stats, speeds, moving = [world.poses.copy()], [world.status.copy()], [], []
    while not world.done and world.time < limit - 1e-9:
        obs = world.observe()
        targets = np.full((sc.n, 2), np.nan)
        for i, p in enumerate(paths):
            if len(p):
                targets[i] = running_target(p, obs.poses[i], horizon).point[0]
        if tracker is not None:
            neighbours = tracker(world.time, obs.scans, obs.poses, obs.velocities)
        else:
            neighbours = truth_neighbours(world, rng, noisy)
        step = StepInput(obs.scans, obs.poses, obs.velocities, world.goals.copy(), paths,
                         targets, neighbours, world.status == ACTIVE, world.time)
        cmds = np.asarray(policy.act(step), dtype=float).reshape(sc.n, 2)
        moving.append(world.status == ACTIVE)
        world.step(cmds)
        speeds.append(np.abs(world.velocities[:, 0]))
        if record:
            traj.append(world.poses.copy())
            stats.append(world.status.copy())
    speeds_a = np.array(speeds).reshape(-1, sc.n)
    moving_a = np.array(moving).reshape(-1, sc.n)
    records = robot_records(world.status, world.event_time, speeds_a, moving_a, lengths, limit)
    return EpisodeResult(spec, getattr(policy, "name", type(policy).__name__), records,
                         aggregate(records), time.perf_counter() - t_wall,
                         np.array(traj) if record else None,
                         np.array(stats) if record else None, sc, paths)

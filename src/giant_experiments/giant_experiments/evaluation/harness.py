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
from functools import lru_cache

import numpy as np
from giant_common.robot import shared_params
from giant_local_nav.observation import (
    PathProgress,
    disc_neighbours,
    padded_paths,
    running_targets,
)
from giant_local_nav.policy_api import EpisodeContext, Policy, StepInput, params_for
from giant_local_nav.variants import EVAL_NEIGHBOUR_SOURCES
from giant_planner.errors import PlanningError
from giant_planner.grid import OccupancyMap
from giant_planner.planner import GlobalPlanner
from giant_planner.replan import replan_due
from giant_sim.occupancy import GridMap, world_grid
from giant_sim.params import sim_params
from giant_sim.scenarios import Scenario, load_scenario
from giant_sim.world import ACTIVE, World

from giant_experiments.evaluation.metrics import RobotRecord, aggregate, robot_records

NEIGHBOUR_SOURCES = EVAL_NEIGHBOUR_SOURCES
NOISE_MODES = ("paper", "none")


@dataclass(frozen=True)
class EpisodeSpec:
    """Which episode to run. ``safety``: the method's commands pass through the safety layer
    (``methods.make_policy(..., safety=True)``) or go to the robots as they are."""

    scenario: str
    agents: int | None = None
    seed: int = 0
    neighbours: str = "tracker"
    noise: str = "paper"
    max_time_s: float | None = None
    safety: bool = False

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


_PLANNER: GlobalPlanner | None = None
_BACKGROUNDS: dict[tuple, object] = {}
_NO_NEIGHBOURS = np.zeros((0, 4))


def evaluation_planner() -> GlobalPlanner:
    """This process's planner for evaluation episodes.

    One per process, so that a map is prepared (inflated, search graph compiled) once for
    all the episodes on it: ``set_map`` caches by map content. Without a planning-time
    budget: a plan that took long because the machine is loaded must not change a result.
    """
    global _PLANNER
    if _PLANNER is None:
        from giant_planner.params import load_params

        _PLANNER = GlobalPlanner(replace(load_params(), max_planning_time=0.0))
    return _PLANNER


def scenario_grid(sc: Scenario) -> GridMap:
    """The scenario's occupancy grid as sim_node publishes it (sim.yaml ``map_resolution``),
    for the planner and the trackers."""
    return world_grid(sc.geometry, sim_params().map_resolution)


def plan_paths(sc: Scenario, planner: GlobalPlanner | None = None,
               grid: GridMap | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """A* path per robot on the scenario's 0.05 m occupancy grid, and each path's length.

    A robot without a valid plan gets an empty path (it will stop) and the straight-line
    distance as its reference length.
    """
    planner = planner or evaluation_planner()
    gm = grid if grid is not None else scenario_grid(sc)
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


@lru_cache(maxsize=1)
def replan_settings() -> tuple[float, float]:
    """planner.yaml ``replan.distance`` and ``replan.min_interval``: the rule planner_node
    applies, which the harness applies to its episodes too (read once per process, like
    ``shared_params``: not on every episode)."""
    from giant_planner.params import NodeSettings, node_defaults

    s = NodeSettings.from_ros(node_defaults())
    return s.replan_distance, s.replan_min_interval


def protocol() -> str:
    """The episode rules a stored result depends on besides the model: which paths the planner
    draws (its planner.yaml parameters, but the planning-time budget, which evaluation turns
    off), how robots replan and how their running target follows the path (a table cell is
    reused only under the same)."""
    distance, interval = replan_settings()
    plan = asdict(evaluation_planner().params)
    plan.pop("max_planning_time")
    shape = ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in sorted(plan.items()))
    return (f"plan={shape};replan={distance:g}m/{interval:g}s;path_window="
            f"{shared_params().episode.path_window}")


def replan_paths(sc: Scenario, planner: GlobalPlanner, paths: list[np.ndarray],
                 last_plan_s: np.ndarray, positions: np.ndarray, active: np.ndarray,
                 now: float, rule: tuple[float, float]) -> np.ndarray:
    """Replan, in place, every ACTIVE robot that planner_node would replan now (``replan_due``
    on its observed position, as the node sees odometry); returns the replanned rows.

    The map is the one ``plan_paths`` gave ``planner``. A failed plan leaves an empty path
    (the robot stops) that is retried after ``replan.min_interval``, as in the node.
    """
    distance, interval = rule
    rows = []
    for i in np.flatnonzero(active):
        plan = paths[i] if len(paths[i]) else None
        if not replan_due(True, plan, positions[i], now - last_plan_s[i], distance, interval):
            continue
        last_plan_s[i] = now
        try:
            paths[i] = planner.plan(tuple(positions[i]), tuple(sc.goals[i])).points
        except (PlanningError, ArithmeticError, ValueError):
            paths[i] = np.zeros((0, 2))
        rows.append(i)
    return np.array(rows, dtype=np.int64)


def map_background(grid: GridMap, threshold: int):
    """The trackers' ``MapBackground`` of ``grid``, shared by every robot of an episode and
    cached across episodes on the same map: its distance transform is the costly part of
    setting up a tracker, and it only reads the map."""
    from giant_tracker.background import MapBackground

    key = (grid.data.tobytes(), grid.data.shape, grid.resolution, tuple(grid.origin), threshold)
    bg = _BACKGROUNDS.get(key)
    if bg is None:
        if len(_BACKGROUNDS) >= 8:
            _BACKGROUNDS.pop(next(iter(_BACKGROUNDS)))
        bg = _BACKGROUNDS[key] = MapBackground(grid.data, grid.resolution, grid.origin,
                                               threshold)
    return bg


class TrackerNeighbours:
    """The robots' ``giant_tracker`` trackers, fed each robot's noisy scan and odometry, all
    stepped together by one ``giant_tracker.batch.TrackerBatch`` (each robot's tracks are
    what its own ``Tracker`` would give; one batched step costs a fraction of N).

    Only ACTIVE robots' trackers run: a robot that arrived or collided is frozen for the rest
    of the episode and gets no command, so what its tracker would say is never used (such a
    robot gets an empty neighbour list). The trackers share one map background.
    """

    def __init__(self, sc: Scenario, world: World, grid: GridMap | None = None) -> None:
        from giant_common.lidar_beams import beam_layout
        from giant_tracker.batch import TrackerBatch
        from giant_tracker.params import load_params
        from giant_tracker.scan import Scan, make_scan

        params = load_params()
        gm = grid if grid is not None else scenario_grid(sc)
        self.trackers = TrackerBatch(sc.n, params)
        self.trackers.set_map(map_background(gm, params.background.occupied_threshold))
        spec = world.lidar_specs[0]
        a0, inc, _ = beam_layout(spec)
        self.geometry = (float(a0), float(inc), float(spec.range_min), float(spec.range_max))
        make_scan(np.zeros(spec.beams), *self.geometry)  # the geometry is checked once here
        self.scan_type = Scan

    def __call__(self, t: float, scans: np.ndarray, poses: np.ndarray,
                 velocities: np.ndarray, active: np.ndarray | None = None) -> list[np.ndarray]:
        rmax = self.geometry[3]
        ranges = np.where(scans >= rmax, np.inf, scans)  # REP 117, as sim_node
        res = self.trackers.step(t, self.scan_type(ranges, *self.geometry), poses, velocities,
                                 active)
        if res.errors:
            k, why = next(iter(res.errors.items()))
            raise ValueError(f"robot {k}: {why}")
        out = [_NO_NEIGHBOURS] * len(ranges)
        for i in res.rows.tolist():
            out[i] = res.neighbours(i)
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
    """Run one episode of ``policy`` and score it.

    With ``spec.safety`` the policy's commands pass through the safety layer
    (``safety.SafePolicy``; a policy built with ``make_policy(..., safety=True)`` already
    does); a policy behind the layer in an episode without it is a ValueError.
    """
    t_wall = time.perf_counter()
    if getattr(policy, "safety", False) != spec.safety:
        if not spec.safety:
            raise ValueError("a policy behind the safety layer in an episode with "
                             "safety=False: build it with make_policy(..., safety=False)")
        from giant_local_nav.safety import SafePolicy

        policy = SafePolicy(policy)
    sc = load_scenario(spec.scenario, agents=spec.agents, seed=spec.seed)
    noisy = spec.noise == "paper"
    # A policy may declare other robot limits (GA3C-CADRL turns at 5.23 rad/s, as in the paper)
    # and its own LiDAR (DRL-Nav's front 180-degree, 512-beam, 4 m scanner, as in its paper).
    params = params_for(policy, shared_params())
    world = World(sc, seed=spec.seed, noise=noisy, params=params)
    limit = world.params.episode.max_time_s if spec.max_time_s is None else spec.max_time_s
    grid = scenario_grid(sc)
    planner = planner or evaluation_planner()
    initial, lengths = plan_paths(sc, planner, grid)
    paths = list(initial)                  # replanned in place, as planner_node would
    padded = padded_paths(paths)
    horizon = world.params.episode.path_horizon
    progress = PathProgress(sc.n, world.params.episode.path_window)
    rule = replan_settings()
    last_plan_s = np.zeros(sc.n)           # every robot planned at t = 0
    rng = np.random.default_rng(spec.seed + 1_000_003)
    # A policy that declares it ignores neighbours (GIANT without its GNN) needs no trackers.
    needs_neighbours = bool(getattr(policy, "uses_neighbours", True))
    tracker = (TrackerNeighbours(sc, world, grid)
               if spec.neighbours == "tracker" and needs_neighbours else None)
    policy.reset(EpisodeContext.from_params(sc.geometry, sc.n, world.params, seed=spec.seed))
    traj, stats, speeds, moving = [world.poses.copy()], [world.status.copy()], [], []
    while not world.done and world.time < limit - 1e-9:
        obs = world.observe(active_only=True)      # frozen robots' scans are never used
        active = world.status == ACTIVE
        replanned = replan_paths(sc, planner, paths, last_plan_s, obs.poses[:, :2], active,
                                 world.time, rule)
        if len(replanned):
            padded = padded_paths(paths)
            progress.reset(replanned)
        targets = running_targets(padded, obs.poses, horizon, progress)
        if not needs_neighbours:
            neighbours = [_NO_NEIGHBOURS] * sc.n
        elif tracker is not None:
            neighbours = tracker(world.time, obs.scans, obs.poses, obs.velocities, active)
        else:
            neighbours = truth_neighbours(world, rng, noisy)
        step = StepInput(obs.scans, obs.poses, obs.velocities, world.goals.copy(),
                         list(paths), targets, neighbours, active, world.time)
        cmds = np.asarray(policy.act(step), dtype=float).reshape(sc.n, 2)
        moving.append(world.status == ACTIVE)
        world.step(cmds)
        speeds.append(np.abs(world.velocities[:, 0]))
        if record:
            traj.append(world.poses.copy())
            stats.append(world.status.copy())
    speeds_a = np.array(speeds).reshape(-1, sc.n)
    moving_a = np.array(moving).reshape(-1, sc.n)
    records = robot_records(world.status, world.event_time, speeds_a, moving_a, lengths, limit,
                            world.collided_with)
    return EpisodeResult(spec, getattr(policy, "name", type(policy).__name__), records,
                         aggregate(records), time.perf_counter() - t_wall,
                         np.array(traj) if record else None,
                         np.array(stats) if record else None, sc, initial)

"""The training environment: many simulated worlds stepped together, one task's observations.

Each of ``env.worlds`` worlds runs one of the paper's six training scenarios with a robot
count drawn from the curriculum range, in ``giant_sim.batch.BatchWorld`` (the simulator's
kinematics, contact rules and LiDAR on padded arrays). Every robot gets its global path
from the project's A* (``giant_planner``) at the start of its episode. The environment
hands the task (``tasks``: GIANT and its ablations, or DRL-Nav) what the robot would
perceive: LiDAR with the paper's noise, its own pose and velocity with noise, and the other
robots' ground-truth positions and velocities with the same noise (the tracker is too slow
for the training loop; the evaluation also runs the real one). The task turns that into the
model inputs with the same functions the node and the evaluation use, and scores each step.

A robot's episode ends when it arrives (terminal), collides (terminal) or the world's time
limit passes (truncation: bootstrapped, not terminal). A world restarts with a freshly
drawn scenario once none of its robots is active; ``env.curriculum`` says how it is drawn
(``curriculum.ScenarioCurriculum``: uniformly, or more often where robots fail).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from giant_common.robot import shared_params
from giant_local_nav.observation import (
    ObservationConfig,
    PathProgress,
    ScanHistory,
    action_to_command,
    disc_neighbours,
)
from giant_planner.errors import PlanningError
from giant_planner.grid import OccupancyMap
from giant_planner.planner import GlobalPlanner
from giant_sim.batch import BatchWorld
from giant_sim.controllers import goal_seeking
from giant_sim.lidar import beam_angles
from giant_sim.occupancy import occupancy_grid
from giant_sim.scenarios import Scenario, ScenarioError, load_scenario
from giant_sim.world import ACTIVE, ARRIVED, COLLIDED

from giant_experiments.evaluation.splits import training_seed
from giant_experiments.training.config import TrainConfig
from giant_experiments.training.curriculum import ScenarioCurriculum
from giant_experiments.training.tasks import (
    DrlNavTask,
    Perception,
    Task,
    Transition,
    check_task,
    make_task,
)

CAPACITY_SEGMENTS, CAPACITY_DISCS = 40, 16
"""Static objects every world's padded arrays hold at least (more if a training scenario
needs them: ``static_capacity``), so that a reset world always fits the batch."""


def static_capacity(names: list[str] | tuple[str, ...]) -> tuple[int, int]:
    """(segments, discs) to pad the worlds to: the most any of the scenarios ``names`` lays
    out (their counts do not depend on the layout's seed) and at least the defaults."""
    segs, discs = CAPACITY_SEGMENTS, CAPACITY_DISCS
    for name in names:
        g = load_scenario(name, seed=0).geometry
        segs, discs = max(segs, len(g.segments)), max(discs, len(g.discs))
    return segs, discs


@dataclass
class EpisodeStats:
    """Outcomes of the robot-episodes finished since the last ``pop``."""

    arrived: int = 0
    collided: int = 0
    timeout: int = 0
    returns: list[float] = field(default_factory=list)
    plan_failures: int = 0
    by_scenario: dict[str, list[int]] = field(default_factory=dict)
    """scenario name -> [arrived, collided, timed out] robot-episodes"""

    @property
    def episodes(self) -> int:
        return self.arrived + self.collided + self.timeout

    def rates(self) -> dict[str, float]:
        n = max(self.episodes, 1)
        return {"episodes": self.episodes, "success": self.arrived / n,
                "collision": self.collided / n, "timeout": self.timeout / n,
                "return": float(np.mean(self.returns)) if self.returns else float("nan")}


@dataclass
class Step:
    """What one environment step returns (flattened over W x N robot slots)."""

    obs: dict[str, np.ndarray]      # next observation (after any world reset)
    reward: np.ndarray              # (W*N,) for robots that were alive
    terminal: np.ndarray            # arrived or collided this step
    truncated: np.ndarray           # time limit reached while active
    alive: np.ndarray               # slots that act at the next step
    final_obs: dict[str, np.ndarray] | None   # pre-reset observation of truncated robots
    final_idx: np.ndarray           # their slot indices


class VecNavEnv:
    """W worlds x N robot slots of navigation; ``task`` (from the variant, or given) says
    what the robots sense, what the model sees and how a step is rewarded."""

    def __init__(self, cfg: TrainConfig, seed: int = 0, obs_cfg: ObservationConfig | None = None,
                 task: Task | None = None):
        self.cfg = cfg
        self.ec = cfg.env
        self.sp = shared_params()
        self.task = check_task(task) if task is not None else make_task(cfg, self.sp, obs_cfg)
        self.rng = np.random.default_rng(seed)
        self.noise_rng = np.random.default_rng(seed + 7919)
        self.W, self.N = self.ec.worlds, self.ec.max_robots
        self.dt = self.sp.robot.dt
        self.max_steps = int(round(self.ec.max_episode_s / self.dt))
        self.planner = GlobalPlanner()
        self.curriculum = ScenarioCurriculum(self.ec.scenarios, self.ec.curriculum,
                                             self.ec.curriculum_floor, self.ec.curriculum_horizon)
        self.world_names = [""] * self.W       # the curriculum's name of each world's scenario
        scs = [self._sample_scenario(k) for k in range(self.W)]
        self.world = BatchWorld(scs, seed=seed, noise=self.ec.noise,
                                params=self.task.world_params(self.sp),
                                capacity=(self.N, *static_capacity(self.ec.scenarios)))
        self.angles = beam_angles(self.world.params.lidar)
        self.paths = np.zeros((self.W, self.N, 2, 2))
        self.path_len = np.ones((self.W, self.N), dtype=np.int64)
        # the running target follows each path as the navigator and the harness do
        self.progress = PathProgress(self.W * self.N, self.obs_cfg.path_window)
        self.stats = EpisodeStats()
        self.returns = np.zeros((self.W, self.N))
        for k in range(self.W):
            self._plan_world(k)
        self.history = ScanHistory(self.W * self.N, self.obs_cfg)
        self.target = np.zeros((self.W * self.N, 2))
        self.obs_poses = np.zeros((self.W * self.N, 3))
        self.obs = self._observe()
        # the DAgger experts, one per world (built on demand), and the safe expert's episode
        # counter (its recovery's seed)
        self.experts: list = [None] * self.W
        self.expert_episodes = 0

    def __getstate__(self) -> dict:
        """Checkpoints pickle the environment; the planner (compiled tcod graph) is rebuilt."""
        state = dict(self.__dict__)
        state.pop("planner", None)
        state.pop("experts", None)   # RVO2 simulators: rebuilt per world on demand
        return state

    def __setstate__(self, state: dict) -> None:
        if "progress" not in state:     # from before PathProgress: they go on with eq. 3 as is
            w, n = state["W"], state["N"]
            state["progress"] = PathProgress(w * n, 0)
        if "task" not in state:         # from before tasks: the variant's, as it was saved
            drl, obs_cfg = state.pop("drl", None), state.pop("obs_cfg")
            state.pop("variant", None)
            state["task"] = (make_task(state["cfg"], state["sp"], obs_cfg) if drl is None
                             else DrlNavTask(drl, state["sp"], obs_cfg))
        state.setdefault("expert_episodes", 0)
        if "curriculum" not in state:   # from before the curriculum: uniform, as it was drawn
            state["curriculum"] = ScenarioCurriculum(state["ec"].scenarios)
            state["world_names"] = [sc.name for sc in state["world"].scenarios]
        self.__dict__.update(state)
        self.planner = GlobalPlanner()
        self.experts = [None] * self.W

    @property
    def obs_cfg(self) -> ObservationConfig:
        """The task's input layout (path horizon and window, action limits)."""
        return self.task.obs_cfg

    # ------------------------------------------------------------------ scenarios and paths
    def _sample_scenario(self, k: int) -> Scenario:
        """World ``k``'s next scenario (its name goes to ``world_names[k]``)."""
        for _ in range(20):
            name = self.curriculum.draw(self.rng)
            lo, hi = self.ec.robots.get(name, [1, self.N])
            # a world with fewer slots than the range's low end takes as many as it has
            n = int(self.rng.integers(min(lo, self.N), min(hi, self.N) + 1))
            try:
                sc = load_scenario(name, agents=n, seed=training_seed(self.rng))
            except ScenarioError:
                continue
            self.world_names[k] = name
            return sc
        raise RuntimeError("could not lay out a training scenario in 20 tries")

    def _plan_world(self, k: int) -> None:
        sc = self.world.scenarios[k]
        gm = occupancy_grid(sc.geometry, 0.05)
        h, w = gm.shape
        self.planner.set_map(OccupancyMap.from_flat(gm.data.ravel(), w, h, gm.resolution,
                                                    *gm.origin))
        paths = []
        for i in range(sc.n):
            try:
                paths.append(self.planner.plan(tuple(sc.starts[i, :2]), tuple(sc.goals[i])).points)
            except PlanningError:
                self.stats.plan_failures += 1
                paths.append(sc.goals[i][None])   # no path: head for the goal itself
        longest = max(len(p) for p in paths)
        if longest > self.paths.shape[2]:
            grown = np.zeros((self.W, self.N, longest, 2))
            grown[:, :, :self.paths.shape[2]] = self.paths
            self.paths = grown
        self.paths[k] = 0.0
        self.path_len[k] = 1
        self.progress.reset(slice(k * self.N, (k + 1) * self.N))
        for i, p in enumerate(paths):
            self.paths[k, i, :len(p)] = p
            self.paths[k, i, len(p):] = p[-1]
            self.path_len[k, i] = len(p)

    # ------------------------------------------------------------------ observation
    def _observe(self, worlds: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Observation of every slot of ``worlds`` (all when None); pushes their scans."""
        widx = np.arange(self.W) if worlds is None else np.asarray(worlds)
        bw, N = self.world, self.N
        slots = (widx[:, None] * N + np.arange(N)[None]).ravel()
        poses = bw.poses[widx].copy()
        vel = bw.velocities[widx].copy()
        wvel = bw.world_velocities[widx]
        if self.ec.noise:
            p, v = self.sp.noise.position_m, self.sp.noise.velocity_mps
            poses[..., :2] += self.noise_rng.uniform(-p, p, poses[..., :2].shape)
            vel += self.noise_rng.uniform(-v, v, vel.shape)
            wvel = wvel + self.noise_rng.uniform(-v, v, wvel.shape)
        visible = None
        if self.ec.neighbours == "lidar":
            scans, hits = bw.observe_scans(widx, robot_hits=True)
            visible = hits > 0
        else:
            scans = bw.observe_scans(widx)
        self.history.push(scans.reshape(len(slots), -1), slots)
        flat_poses = poses.reshape(-1, 3)
        target = self.progress.target(self.paths[widx].reshape(len(slots), -1, 2), flat_poses,
                                      self.obs_cfg.horizon, self.path_len[widx].reshape(-1),
                                      rows=slots)
        self.target[slots] = target.point
        self.obs_poses[slots] = flat_poses
        return self.task.observation(Perception(
            self.history.frames[slots], flat_poses, vel.reshape(-1, 2),
            bw.goals[widx].reshape(-1, 2), target, poses[..., :2], wvel, bw.exists[widx], visible))

    @property
    def alive(self) -> np.ndarray:
        """(W*N,) robot slots that act now."""
        return self.world.active.reshape(-1)

    def expert_actions(self) -> np.ndarray:
        """Normalised actions of the privileged expert for every slot.

        ``nh-orca``: the NH-ORCA baseline per world with the true states of every robot and
        the running target on its path; ``nh-orca-safe``: the same behind the safety layer
        (``giant_local_nav.safety``, local_nav.yaml's settings) on each robot's noisy scans,
        a teacher meant not to clip wall ends and door jambs and to back out of deadlocks
        (compare the two on the development split, ``giant_eval --method nh-orca --safety
        on|off``); the student still runs alone. ``potential_field``: the built-in
        controller on the shown running target with the true pose and the current scan.
        """
        if self.cfg.bc.expert == "potential_field":
            poses = self.world.poses.reshape(-1, 3)
            cmds = goal_seeking(poses, self.target, self.history.frames[:, -1], self.angles,
                                self.sp.robot)
        else:
            cmds = self._orca_commands()
        return np.column_stack([cmds[:, 0] / self.sp.robot.v_max,
                                cmds[:, 1] / self.sp.robot.w_max])

    def _orca_commands(self) -> np.ndarray:
        """(W*N, 2) NH-ORCA commands (behind the safety layer for ``nh-orca-safe``) from the
        true state of every world."""
        out = np.zeros((self.W, self.N, 2))
        for k in range(self.W):
            if self.experts[k] is None:
                self.experts[k] = self._new_expert(k)
            out[k, :self.world.scenarios[k].n] = self.experts[k].act(self.expert_input(k))
        return out.reshape(-1, 2)

    @property
    def safe_expert(self) -> bool:
        return self.cfg.bc.expert == "nh-orca-safe"

    def _new_expert(self, k: int):
        """NH-ORCA for world ``k``'s episode, reset on its layout (behind the safety layer,
        whose recovery draws from a per-episode counter: the environment's generators stay as
        they are for the other experts)."""
        from giant_local_nav.policy_api import EpisodeContext

        from giant_experiments.baselines import make_baseline

        sc, seed = self.world.scenarios[k], 0
        expert = make_baseline("nh-orca")
        if self.safe_expert:
            from giant_local_nav.safety import SafePolicy

            expert = SafePolicy(expert)
            self.expert_episodes += 1
            seed = self.expert_episodes
        # the safety layer reads the scans the worlds cast (the task's LiDAR)
        expert.reset(EpisodeContext.from_params(
            sc.geometry, sc.n, self.world.params if self.safe_expert else self.sp, seed=seed))
        return expert

    def expert_input(self, k: int):
        """World ``k``'s true state as a ``StepInput`` (the robots' noisy scans for the safe
        expert; NH-ORCA itself reads none)."""
        from giant_local_nav.policy_api import StepInput

        bw, N, n = self.world, self.N, self.world.scenarios[k].n
        poses = bw.poses[k, :n]
        pts, v, _ = disc_neighbours(poses[None, :, :2], bw.world_velocities[None, k, :n],
                                    self.sp.robot.radius)
        paths = [self.paths[k, i, :self.path_len[k, i]] for i in range(n)]
        target = self.progress.target(self.paths[k, :n], poses, self.obs_cfg.horizon,
                                      self.path_len[k, :n], rows=np.arange(n) + k * N,
                                      advance=False).point
        scans = self.history.frames[k * N:k * N + n, -1] if self.safe_expert else np.zeros((n, 1))
        return StepInput(scans, poses, bw.velocities[k, :n], bw.goals[k, :n], paths, target,
                         [np.column_stack([pts[0, i], v[0, i]]) for i in range(n)],
                         bw.active[k, :n], float(bw.time[k]))

    # ------------------------------------------------------------------ stepping
    def step(self, actions: np.ndarray) -> Step:
        """Apply normalised actions (W*N, 2) to every alive slot; returns the transition."""
        bw, W, N = self.world, self.W, self.N
        cmds = action_to_command(np.asarray(actions).reshape(-1, 2), self.obs_cfg).reshape(W, N, 2)
        was = bw.active.copy()
        prev = bw.poses[..., :2].copy()
        target = self.target.reshape(W, N, 2).copy()
        bw.step(cmds)
        arrived = was & (bw.status == ARRIVED)
        collided = was & (bw.status == COLLIDED)
        gap = bw.static_clearance() if self.cfg.reward.static else None   # GIANT's r_static
        r = self.task.reward(Transition(arrived, collided, prev, bw.poses[..., :2], target, cmds,
                                        bw.exists, gap))
        r = np.where(was, r, 0.0).astype(np.float32)
        self.returns += r
        timeout = bw.steps >= self.max_steps
        terminal = arrived | collided
        truncated = was & ~terminal & timeout[:, None]
        obs = self._observe()
        final_idx = np.flatnonzero(truncated.reshape(-1))
        final_obs = {k: v[final_idx].copy() for k, v in obs.items()} if len(final_idx) else None
        ended = terminal | truncated
        st = self.stats
        st.arrived += int(arrived.sum())
        st.collided += int(collided.sum())
        st.timeout += int(truncated.sum())
        st.returns.extend(self.returns[ended].tolist())
        self.returns[ended] = 0.0
        self._record_outcomes(arrived, collided, truncated)
        reset = np.flatnonzero(~np.any(bw.status == ACTIVE, axis=1) | timeout)
        if len(reset):
            for k in reset:
                bw.reset_world(int(k), self._sample_scenario(int(k)))
                self._plan_world(int(k))
                self.experts[int(k)] = None
            slots = (reset[:, None] * N + np.arange(N)[None]).ravel()
            self.history.reset(slots)
            fresh = self._observe(reset)
            for key in obs:
                obs[key][slots] = fresh[key]
        self.obs = obs
        return Step(obs, r.reshape(-1), terminal.reshape(-1), truncated.reshape(-1),
                    self.alive.copy(), final_obs, final_idx)

    def _record_outcomes(self, arrived: np.ndarray, collided: np.ndarray,
                         truncated: np.ndarray) -> None:
        """Per-scenario outcome counts for the log, and the curriculum's success rates."""
        a, c, t = arrived.sum(axis=1), collided.sum(axis=1), truncated.sum(axis=1)
        for k in np.flatnonzero(a + c + t):
            name = self.world_names[k]
            counts = self.stats.by_scenario.setdefault(name, [0, 0, 0])
            counts[0] += int(a[k])
            counts[1] += int(c[k])
            counts[2] += int(t[k])
            self.curriculum.record(name, int(a[k]), int(a[k] + c[k] + t[k]))

    def pop_stats(self) -> EpisodeStats:
        st, self.stats = self.stats, EpisodeStats()
        return st

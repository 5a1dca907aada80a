"""GA3C-CADRL baseline: the published IROS18 checkpoint driving our differential-drive robots.

Observation (exactly as gym-collision-avoidance 0.0.3 builds it; our stored parity pairs
check it against that code): the ego frame has x pointing from the robot to its goal -- here
the running target on the robot's own A* path -- and y 90 degrees to the left. Host
features: distance to the goal, heading relative to the goal direction (wrapped to
[-pi, pi)), preferred speed, radius. Each other agent: position and velocity in the ego
frame, its radius, the combined radius, the distance between the two surfaces. The closest
``max_others`` agents (by surface distance rounded to 1 cm, ties by lateral position) are
fed closest LAST. Other agents are the robot's perceived neighbours (discs of our radius,
centred one radius behind the reported closest point) and the nearest static discs standing
for walls and round obstacles (zero velocity).

Action: the most probable of the 11 discrete actions [speed fraction of pref_speed,
heading change]; our robot drives v = fraction * pref_speed and turns at
w = change / turn_time_s (default: one control period), clamped to w_max. The original
agent turns instantly; the paper therefore let GA3C-CADRL turn at up to 5.23 rad/s, which
this policy requests through ``robot_overrides`` (``policy_api.robot_params_for``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from giant_local_nav.policy_api import (
    EpisodeContext,
    StepInput,
    finalize_commands,
    neighbour_centres,
    usable_robots,
)

from giant_experiments.baselines.config import Ga3cConfig, load_baseline_config
from giant_experiments.baselines.ga3c_network import HOST, OTHER, Ga3cNetwork
from giant_experiments.baselines.static_obstacles import wall_discs


def wrap_half_open(a: np.ndarray | float) -> np.ndarray:
    """Angle in [-pi, pi), as the package's ``util.wrap``."""
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def ga3c_observation(position: np.ndarray, heading: float, goal: np.ndarray, radius: float,
                     pref_speed: float, others: np.ndarray, max_others: int,
                     slots: int = 19, sensing_horizon: float = np.inf) -> np.ndarray:
    """The network's raw input vector (1 + 4 + 7 * slots,) for one robot.

    ``others`` (M, 5): x, y, vx, vy, radius of every other agent (world frame).
    """
    pos = np.asarray(position, dtype=float)
    to_goal = np.asarray(goal, dtype=float) - pos
    dist = float(np.hypot(*to_goal))
    prll = to_goal / dist if dist > 1e-8 else to_goal
    orth = np.array([-prll[1], prll[0]])
    x = np.zeros(1 + HOST + OTHER * slots)
    x[1:1 + HOST] = [dist, wrap_half_open(heading - np.arctan2(prll[1], prll[0])), pref_speed,
                     radius]
    o = np.asarray(others, dtype=float).reshape(-1, 5)
    rel = o[:, :2] - pos
    centre = np.hypot(rel[:, 0], rel[:, 1])
    o, rel, centre = o[centre <= sensing_horizon], rel[centre <= sensing_horizon], \
        centre[centre <= sensing_horizon]
    if len(o) == 0 or max_others == 0:
        return x
    surface = centre - radius - o[:, 4]
    p_orth = rel @ orth
    key = np.round(surface, 2)
    keep = np.lexsort((p_orth, key))[:max_others]           # the closest ones ...
    keep = keep[np.lexsort((p_orth[keep], -key[keep]))]       # ... fed closest last
    rows = np.column_stack([rel[keep] @ prll, p_orth[keep], o[keep, 2:4] @ prll,
                            o[keep, 2:4] @ orth, o[keep, 4], radius + o[keep, 4], surface[keep]])
    x[0] = len(keep)
    x[1 + HOST:1 + HOST + OTHER * len(keep)] = rows.ravel()
    return x


class Ga3cCadrlPolicy:
    """GA3C-CADRL for N robots (implements ``policy_api.Policy``)."""

    name = "ga3c-cadrl"

    def __init__(self, config: Ga3cConfig | None = None, network: Ga3cNetwork | None = None
                 ) -> None:
        self.cfg = config or load_baseline_config().ga3c_cadrl
        self.net = network or Ga3cNetwork.load(Path(self.cfg.model) if self.cfg.model else None)
        if self.cfg.max_others > self.net.max_others:
            raise ValueError(f"ga3c_cadrl.max_others={self.cfg.max_others} exceeds the "
                             f"network's {self.net.max_others} slots")
        self.ctx: EpisodeContext | None = None
        self.stats = {"stopped_bad_neighbours": 0}
        self.robot_overrides = ({"w_max": self.cfg.w_max_radps} if self.cfg.w_max_radps > 0
                                else {})

    def reset(self, context: EpisodeContext) -> None:
        """New episode: lay the static discs along the scenario's walls."""
        self.ctx = context
        self.statics = wall_discs(context.geometry, self.cfg.wall_disc_radius_m,
                                  self.cfg.wall_disc_spacing_m)
        self.stats = {"stopped_bad_neighbours": 0}

    @property
    def pref_speed(self) -> float:
        return self.cfg.pref_speed_mps or self.ctx.robot.v_max

    def observations(self, step: StepInput, robots: np.ndarray) -> np.ndarray:
        """(len(robots), 138) network inputs of the given robots."""
        ctx, cfg = self.ctx, self.cfg
        radius = ctx.robot.radius + cfg.radius_inflation_m
        out = np.zeros((len(robots), self.net.input_size))
        for row, i in enumerate(robots):
            pos = step.poses[i, :2]
            nb = neighbour_centres(step.neighbours[i], pos, ctx.robot.radius)
            others = [np.column_stack([nb, np.full(len(nb), ctx.robot.radius)])]
            if len(self.statics) and cfg.max_wall_discs > 0:
                s = self.visible_statics(pos, radius)
                others.append(np.column_stack([s[:, :2], np.zeros((len(s), 2)), s[:, 2]]))
            out[row] = ga3c_observation(pos, float(step.poses[i, 2]), step.targets[i], radius,
                                        self.pref_speed, np.vstack(others), cfg.max_others,
                                        self.net.max_others, cfg.sensing_horizon_m)
        return out

    def visible_statics(self, position: np.ndarray, radius: float) -> np.ndarray:
        """The static discs robot at ``position`` is shown (K, 3): the nearest one in each of
        ``wall_sectors`` directions within ``wall_range_m``, then the ``max_wall_discs``
        nearest of those. Why sectors: the nearest discs of a long wall all sit beside the
        robot; one per direction also shows the wall ahead, where the robot is going."""
        cfg, st = self.cfg, self.statics
        rel = st[:, :2] - position
        gap = np.hypot(rel[:, 0], rel[:, 1]) - st[:, 2] - radius
        near = np.nonzero(gap <= cfg.wall_range_m)[0]
        if len(near) == 0:
            return np.zeros((0, 3))
        sector = ((np.arctan2(rel[near, 1], rel[near, 0]) + np.pi) / (2 * np.pi)
                  * cfg.wall_sectors).astype(int) % cfg.wall_sectors
        order = np.lexsort((gap[near], sector))                  # by sector, nearest first
        first = np.ones(len(order), bool)
        first[1:] = sector[order][1:] != sector[order][:-1]
        winners = near[order[first]]
        winners = winners[np.argsort(gap[winners], kind="stable")[:cfg.max_wall_discs]]
        return st[winners]

    def decode(self, probs: np.ndarray) -> np.ndarray:
        """(B, 11) probabilities -> (B, 2) (v, w) commands of our robot."""
        a = self.net.actions[np.argmax(probs, axis=1)]
        w_max = self.ctx.robot.w_max
        turn_time = self.cfg.turn_time_s or self.ctx.robot.dt
        return np.column_stack([a[:, 0] * self.pref_speed,
                                np.clip(a[:, 1] / turn_time, -w_max, w_max)])

    def act(self, step: StepInput) -> np.ndarray:
        """(N, 2) commands; robots with unusable input or NaN neighbours stop."""
        if self.ctx is None:
            raise RuntimeError("Ga3cCadrlPolicy.act called before reset")
        ok = usable_robots(step)
        for i in np.nonzero(ok)[0]:
            if not np.all(np.isfinite(step.neighbours[i])):
                self.stats["stopped_bad_neighbours"] += 1
                ok[i] = False
        cmds = np.zeros((step.n, 2))
        robots = np.nonzero(ok)[0]
        if len(robots):
            cmds[robots] = self.decode(self.net.probs(self.observations(step, robots)))
        cmds[~ok] = 0.0
        return finalize_commands(cmds, step, self.ctx.robot)

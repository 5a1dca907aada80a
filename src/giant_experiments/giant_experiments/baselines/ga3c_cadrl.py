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


def ga3c_observations(positions: np.ndarray, headings: np.ndarray, goals: np.ndarray,
                      radius: float, pref_speed: float, others: np.ndarray, present: np.ndarray,
                      max_others: int, slots: int = 19, sensing_horizon: float = np.inf
                      ) -> np.ndarray:
    """``ga3c_observation`` of R robots at once (R, 1 + 4 + 7 * slots): row r is robot r's,
    with ``others[r][present[r]]`` as its other agents.

    ``others`` (R, C, 5) x, y, vx, vy, radius, padded; ``present`` (R, C) marks each robot's
    real rows (their order is that robot's agent order, which breaks full ties).
    """
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    to_goal = np.asarray(goals, dtype=float).reshape(-1, 2) - pos
    dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
    prll = np.divide(to_goal, dist[:, None], out=to_goal.copy(), where=dist[:, None] > 1e-8)
    orth = np.column_stack([-prll[:, 1], prll[:, 0]])
    x = np.zeros((len(pos), 1 + HOST + OTHER * slots))
    x[:, 1] = dist
    x[:, 2] = wrap_half_open(np.asarray(headings, dtype=float) - np.arctan2(prll[:, 1],
                                                                             prll[:, 0]))
    x[:, 3:5] = pref_speed, radius
    o = np.asarray(others, dtype=float)
    rel = o[:, :, :2] - pos[:, None]
    centre = np.hypot(rel[..., 0], rel[..., 1])
    unseen = ~(np.asarray(present, dtype=bool) & (centre <= sensing_horizon))
    if max_others == 0 or unseen.all():
        return x
    surface = centre - radius - o[:, :, 4]
    p_orth = _rowdot(rel, orth)
    key = np.round(surface, 2)
    robot = np.arange(len(pos))[:, None]
    # ``fed`` (R, min(C, max_others)): flat indices into the (R * C) agents, unseen ones last
    fed = np.lexsort((p_orth, key, unseen))[:, :max_others] + robot * o.shape[1]
    k_orth, k_key, k_unseen = (a.ravel()[fed] for a in (p_orth, key, unseen))  # the closest
    fed = fed[robot, np.lexsort((k_orth, -k_key, k_unseen))]   # ones ... fed closest last
    o, rel = o.reshape(-1, 5)[fed], rel.reshape(-1, 2)[fed]
    vel = o[..., 2:4].copy()
    rows = np.stack([_rowdot(rel, prll), p_orth.ravel()[fed], _rowdot(vel, prll),
                     _rowdot(vel, orth), o[..., 4], radius + o[..., 4], surface.ravel()[fed]],
                    axis=-1)
    count = np.minimum((~unseen).sum(axis=1), max_others)
    rows[np.arange(fed.shape[1]) >= count[:, None]] = 0.0
    x[:, 0] = count
    x[:, 1 + HOST:1 + HOST + OTHER * fed.shape[1]] = rows.reshape(len(pos), -1)
    return x


def _rowdot(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(R, C) dot products of each robot's rows a[r] (R, C, 2) with its vector v[r] (R, 2),
    as one matrix-vector product per robot, like ``ga3c_observation``'s ``rel @ prll``, so
    that the two round alike."""
    return (a @ v[:, :, None])[:, :, 0]


def group_rank(group: np.ndarray) -> np.ndarray:
    """Position of each element within its run of equal values of sorted ``group``."""
    return np.arange(len(group)) - np.searchsorted(group, group)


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
        self._x_order = np.argsort(self.statics[:, 0], kind="stable")
        self._x_sorted = self.statics[self._x_order, 0]
        self._max_static_radius = float(self.statics[:, 2].max(initial=0.0))
        self.stats = {"stopped_bad_neighbours": 0}

    @property
    def pref_speed(self) -> float:
        return self.cfg.pref_speed_mps or self.ctx.robot.v_max

    def observations(self, step: StepInput, robots: np.ndarray) -> np.ndarray:
        """(len(robots), 138) network inputs of the given robots: each one's neighbours
        (disc centres), then the static discs it is shown."""
        ctx, cfg = self.ctx, self.cfg
        radius = ctx.robot.radius + cfg.radius_inflation_m
        pos = step.poses[robots, :2]
        nbs = [np.reshape(step.neighbours[i], (-1, 4)) for i in robots]
        counts = np.array([len(nb) for nb in nbs], dtype=int)
        owner = np.repeat(np.arange(len(robots)), counts)
        slot = group_rank(owner)
        centres = neighbour_centres(np.concatenate(nbs), pos[owner], ctx.robot.radius)
        statics = np.zeros((len(robots), 0, 3))
        shown = np.zeros((len(robots), 0), bool)
        if len(self.statics) and cfg.max_wall_discs > 0:
            statics, shown = self.visible_statics(pos, radius)
        m = int(counts.max(initial=0))
        others = np.zeros((len(robots), m + statics.shape[1], 5))
        present = np.zeros(others.shape[:2], bool)
        others[owner, slot, :4] = centres
        others[owner, slot, 4] = ctx.robot.radius
        present[owner, slot] = True
        others[:, m:, :2], others[:, m:, 4] = statics[..., :2], statics[..., 2]
        present[:, m:] = shown
        return ga3c_observations(pos, step.poses[robots, 2], step.targets[robots], radius,
                                 self.pref_speed, others, present, cfg.max_others,
                                 self.net.max_others, cfg.sensing_horizon_m)

    def visible_statics(self, positions: np.ndarray, radius: float
                        ) -> tuple[np.ndarray, np.ndarray]:
        """The static discs each robot at ``positions`` (R, 2) is shown, (R, K, 3) and which of
        those rows are real (R, K): the nearest one in each of ``wall_sectors`` directions
        within ``wall_range_m``, then the ``max_wall_discs`` nearest of those, nearest first
        (ties: the lower sector, the lower disc index). Why sectors: the nearest discs of a
        long wall all sit beside the robot; one per direction also shows the wall ahead,
        where the robot is going."""
        cfg, st = self.cfg, self.statics
        # Only discs within ``reach`` in x can be in range: look at that window of the discs
        # sorted by x (the margin keeps a disc exactly at the range in).
        reach = cfg.wall_range_m + radius + self._max_static_radius + 1e-6
        lo = np.searchsorted(self._x_sorted, positions[:, 0] - reach)
        hi = np.searchsorted(self._x_sorted, positions[:, 0] + reach, side="right")
        robot = np.repeat(np.arange(len(positions)), hi - lo)
        disc = self._x_order[lo[robot] + group_rank(robot)]
        dx, dy = st[disc, 0] - positions[robot, 0], st[disc, 1] - positions[robot, 1]
        gap = np.hypot(dx, dy) - st[disc, 2] - radius
        near = gap <= cfg.wall_range_m
        robot, disc, gap, dx, dy = robot[near], disc[near], gap[near], dx[near], dy[near]
        sector = ((np.arctan2(dy, dx) + np.pi) / (2 * np.pi)
                  * cfg.wall_sectors).astype(int) % cfg.wall_sectors
        group = robot * cfg.wall_sectors + sector
        order = np.lexsort((disc, gap, group))         # by robot and sector, nearest first
        first = np.ones(len(order), bool)
        first[1:] = group[order][1:] != group[order][:-1]
        winners = order[first]
        winners = winners[np.lexsort((gap[winners], robot[winners]))]
        rank = group_rank(robot[winners])
        winners, rank = winners[rank < cfg.max_wall_discs], rank[rank < cfg.max_wall_discs]
        out = np.zeros((len(positions), int(rank.max(initial=-1)) + 1, 3))
        shown = np.zeros(out.shape[:2], bool)
        out[robot[winners], rank] = st[disc[winners]]
        shown[robot[winners], rank] = True
        return out, shown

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
        nbs = [np.reshape(nb, (-1, 4)) for nb in step.neighbours]
        owner = np.repeat(np.arange(step.n), [len(nb) for nb in nbs])
        bad = np.zeros(step.n, bool)
        bad[owner[~np.isfinite(np.concatenate([np.zeros((0, 4)), *nbs])).all(axis=1)]] = True
        self.stats["stopped_bad_neighbours"] += int(np.count_nonzero(ok & bad))
        ok &= ~bad
        cmds = np.zeros((step.n, 2))
        robots = np.nonzero(ok)[0]
        if len(robots):
            cmds[robots] = self.decode(self.net.probs(self.observations(step, robots)))
        cmds[~ok] = 0.0
        return finalize_commands(cmds, step, self.ctx.robot)

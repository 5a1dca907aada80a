"""NH-ORCA baseline: ORCA (RVO2 through ``pyrvo``) plus the non-holonomic extension.

Per robot and step:

1. Preferred velocity: towards the running target on the robot's own A* path at v_max,
   slowing linearly within ``goal_slowdown_m`` of the final goal.
2. ORCA half-planes from RVO2 for what THIS robot perceives: its own pose and last planned
   holonomic velocity; the neighbours of ``StepInput.neighbours``, each a robot of the same
   radius (centre one radius behind the reported closest point), avoiding reciprocally; the
   scenario's walls and round obstacles as polygons. Every radius is r + safety margin + E,
   the tracking error bound. E shrinks (down to ``min_tracking_error_m``) when the robot is
   already closer than that to a wall, or than half the gap to a neighbour: the guarantee
   "the real robot stays within E of the collision-free holonomic path" only holds while the
   enlarged disc is free.
3. ORCA's linear program (``linear_program``) with the allowed-holonomic-velocity polygon of
   the differential-drive robot for that E (``nonholonomic``) as extra hard constraints.
4. The holonomic velocity mapped to (v, w) over the tracking time T. When ORCA leaves only
   (almost) zero velocity, the robot turns in place towards its preferred direction (turning
   never moves a disc robot, so it is always safe). Finally the forward speed is capped so
   that the REAL velocity (along the heading) keeps to the ORCA half-planes that zero
   velocity satisfies (``real_speed_limit``): ORCA restarts from the real position every
   step, and without this cap a robot sliding along a wall with a slight heading error
   creeps into it step after step.

How RVO2 is used: one simulator holds the static obstacles (processed once per episode) and a
pool of agents. For robot i, agent 0 is robot i and agents 1..M its max_neighbors closest
perceived neighbours within neighbor_dist (RVO2 would ignore the others anyway); unused pool
agents are parked far apart outside everybody's range. After ``do_step`` only agent 0's ORCA
lines are read (RVO2 pushes the obstacle lines first, then exactly one line per agent
neighbour). The pool is never cleared: ``clear_agents`` in pyrvo 0.4.3 frees the agents but
leaves them in RVO2's k-d tree (use after free).

Unsafe input stops the robot: a non-finite pose, velocity or target, no path, or a NaN in
its neighbour list.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyrvo
from giant_common.geometry import clearance
from giant_local_nav.policy_api import (
    EpisodeContext,
    StepInput,
    finalize_commands,
    neighbour_centres,
    usable_robots,
)

from giant_experiments.baselines import linear_program, nonholonomic
from giant_experiments.baselines.config import NhOrcaConfig, load_baseline_config
from giant_experiments.baselines.static_obstacles import obstacle_polygons

_PARK = 1.0e4          # parked pool agents sit at (_PARK + k * spacing, _PARK)


def real_speed_limit(points: Sequence[Sequence[float]], dirs: Sequence[Sequence[float]],
                     unit: Sequence[float], tolerance: float = 1e-3) -> float:
    """Largest speed s >= 0 such that the robot's REAL velocity s * ``unit`` (its heading
    over the step) keeps to every ORCA half-plane that zero velocity satisfies, up to
    ``tolerance`` (m/s): det(d, p - s u) <= tolerance for each such line (p, d); inf when
    none limits it. A small tolerance on the static lines keeps a robot driving along a line
    that passes (almost) through the origin -- sliding along a wall it touches with its
    enlarged disc -- from being stopped by rounding; the lines of other robots get none (in a
    jam, sliding along them pushes robots into each other).

    Why: ORCA only constrains the holonomic velocity; tracking it, the real robot moves along
    its heading and may creep towards a wall it is sliding along (or a robot it is passing),
    step after step, since every step restarts from the real position. Slowing the forward
    motion (never the turning) keeps the real motion within the same constraints; lines that
    zero velocity violates (reciprocal ones in a jam) cannot be helped by slowing and are
    left to the linear program.

    Lines as (K, 2) arrays or lists of (x, y) floats; a loop on floats, since K is small.
    """
    ux, uy = float(unit[0]), float(unit[1])
    best = np.inf
    for (px, py), (dx, dy) in zip(points, dirs, strict=True):
        c0 = dx * py - dy * px                  # det(d, p)
        c1 = dx * uy - dy * ux                  # det(d, u)
        if c0 <= 0.0 and c1 < 0.0:
            s = (c0 - tolerance) / c1
            if s < best:
                best = s
    return best if best == np.inf else float(max(0.0, best))


class NhOrcaPolicy:
    """NH-ORCA for N differential-drive robots (implements ``policy_api.Policy``)."""

    name = "nh-orca"

    def __init__(self, config: NhOrcaConfig | None = None) -> None:
        self.cfg = config or load_baseline_config().nh_orca
        self.ctx: EpisodeContext | None = None
        self._polygons: dict[int, np.ndarray] = {}
        self.stats = {"stopped_bad_neighbours": 0, "infeasible": 0}

    # ------------------------------------------------------------------ episode
    def reset(self, context: EpisodeContext) -> None:
        """New episode: build the RVO2 obstacle set and clear all per-robot state."""
        cfg, robot = self.cfg, context.robot
        self.ctx = context
        self.radius = robot.radius + cfg.tracking_error_m + cfg.safety_margin_m
        self._polygons = {}
        self.sim = pyrvo.RVOSimulator()
        self.sim.set_time_step(float(robot.dt))
        self.sim.set_agent_defaults(cfg.neighbor_dist_m, cfg.max_neighbors, cfg.time_horizon_s,
                                    cfg.time_horizon_obst_s, self.radius, robot.v_max)
        for poly in obstacle_polygons(context.geometry, cfg.wall_half_thickness_m,
                                      cfg.disc_sides):
            self.sim.add_obstacle([tuple(map(float, v)) for v in poly])
        self.sim.process_obstacles()
        self._pool = 0
        self._used = 0
        self._radii: list[float | None] = []     # radius last set per pool agent
        self._park_spacing = 2.0 * cfg.neighbor_dist_m + 2.0 * self.radius + 1.0
        self.last_velocity = np.zeros((context.n_robots, 2))
        self.stats = {"stopped_bad_neighbours": 0, "infeasible": 0}

    # ------------------------------------------------------------------ step
    def act(self, step: StepInput) -> np.ndarray:
        """(N, 2) commands (v, w); see the module docstring."""
        if self.ctx is None:
            raise RuntimeError("NhOrcaPolicy.act called before reset")
        n = step.n
        cmds = np.zeros((n, 2))
        ok = usable_robots(step)
        wall_gap = np.full(n, np.inf)
        if np.any(ok):
            wall_gap[ok] = clearance(step.poses[ok, :2], self.ctx.geometry)
        gaps, poses = wall_gap.tolist(), step.poses.tolist()
        targets, goals = step.targets.tolist(), step.goals.tolist()
        for i, nb, dist in self._perceived(step, ok):
            error = self.tracking_error(gaps[i], min(dist) if dist else np.inf)
            cmds[i] = self._robot_command(i, poses[i], targets[i], goals[i], nb, dist, error)
        cmds[~ok] = 0.0
        self.last_velocity[~ok] = 0.0
        return finalize_commands(cmds, step, self.ctx.robot)

    def _perceived(self, step: StepInput, ok: np.ndarray
                   ) -> list[tuple[int, list[list[float]], list[float]]]:
        """(i, neighbour rows as disc centres, their distances from robot i) for each usable
        robot i whose neighbour list is finite, in robot order; a robot with a NaN or inf
        in its list is counted and marked not ``ok`` (it stops). All robots at once: the
        operations are elementwise, so each robot's values are those of its own."""
        robots = np.nonzero(ok)[0]
        rows = [np.asarray(step.neighbours[i], dtype=float).reshape(-1, 4) for i in robots]
        counts = np.array([len(r) for r in rows], dtype=int)
        owner = np.repeat(np.arange(len(robots)), counts)
        nb = np.concatenate(rows) if len(rows) else np.zeros((0, 4))
        bad = np.zeros(len(robots), dtype=bool)
        bad[owner[~np.all(np.isfinite(nb), axis=1)]] = True
        self.stats["stopped_bad_neighbours"] += int(np.count_nonzero(bad))
        ok[robots[bad]] = False
        keep = ~bad[owner]
        nb, owner = nb[keep], owner[keep]
        position = step.poses[robots[owner], :2]
        nb = neighbour_centres(nb, position, self.ctx.robot.radius)
        dist = np.hypot(*(nb[:, :2] - position).T).tolist()
        nb = nb.tolist()
        ends = np.cumsum(np.where(bad, 0, counts)).tolist()
        return [(int(i), nb[e - c:e], dist[e - c:e])
                for i, b, c, e in zip(robots.tolist(), bad.tolist(), counts.tolist(), ends,
                                      strict=True) if not b]

    def preferred_velocity(self, position: Sequence[float], target: Sequence[float],
                           goal: Sequence[float]) -> tuple[float, float]:
        """Towards the running target at v_max, slower within goal_slowdown_m of the goal."""
        robot = self.ctx.robot
        px, py = float(position[0]), float(position[1])
        dx, dy = float(target[0]) - px, float(target[1]) - py
        dist = float(np.hypot(dx, dy))
        if dist < 1e-9:
            return (0.0, 0.0)
        speed = robot.v_max
        if self.cfg.goal_slowdown_m > 0:
            to_goal = float(np.hypot(float(goal[0]) - px, float(goal[1]) - py))
            speed *= min(1.0, to_goal / self.cfg.goal_slowdown_m)
        return (dx / dist * speed, dy / dist * speed)

    def tracking_error(self, wall_gap: float, nearest: float) -> float:
        """E for this robot now: the configured bound, shrunk so that the enlarged disc
        (r + margin + E) does not reach a wall (``wall_gap`` away) or past half the gap to
        the ``nearest`` neighbour's centre (inf: none)."""
        cfg, r = self.cfg, self.ctx.robot.radius
        free = wall_gap - r - cfg.safety_margin_m
        if nearest != np.inf:
            free = min(free, 0.5 * (nearest - 2.0 * r) - cfg.safety_margin_m)
        return float(nonholonomic._clip(free, cfg.min_tracking_error_m, cfg.tracking_error_m))

    def allowed_polygon(self, error: float) -> np.ndarray:
        """The allowed-velocity polygon for tracking error ``error`` (cached per mm)."""
        key = int(round(error * 1000.0))
        poly = self._polygons.get(key)
        if poly is None:
            robot = self.ctx.robot
            poly = nonholonomic.allowed_polygon(self.cfg.tracking_time_s, robot.w_max,
                                                robot.v_max, key / 1000.0,
                                                self.cfg.polygon_samples)
            self._polygons[key] = poly
        return poly

    def _robot_command(self, i: int, pose: list[float], target: list[float],
                       goal: list[float], nb: list[list[float]], dist: list[float],
                       error: float) -> tuple[float, float]:
        cfg, robot = self.cfg, self.ctx.robot
        heading = pose[2]
        pref = self.preferred_velocity(pose, target, goal)
        lines_p, lines_d, n_obst = self._lines(pose, self.last_velocity[i].tolist(),
                                               self._closest(nb, dist),
                                               robot.radius + cfg.safety_margin_m + error)
        poly_p, poly_d = nonholonomic.polygon_line_lists(self.allowed_polygon(error), heading)
        u, feasible = linear_program.solve(poly_p + lines_p, poly_d + lines_d,
                                           len(poly_p) + n_obst, robot.v_max, pref)
        if not feasible:
            self.stats["infeasible"] += 1
        self.last_velocity[i] = u
        v, w = nonholonomic.holonomic_to_unicycle(u, heading, cfg.tracking_time_s,
                                                  robot.w_max, robot.v_max)
        if np.hypot(*u) < 1e-3 and np.hypot(*pref) > 1e-3:
            # ORCA says "stay": turn in place towards where the robot wants to go.
            z = np.exp(1j * (np.arctan2(pref[1], pref[0]) - heading))
            theta = float(np.arctan2(z.imag, z.real))                # np.angle(z)
            v = 0.0
            w = theta / float(nonholonomic.tracking_time(theta, cfg.tracking_time_s,
                                                         robot.w_max))
        heading = heading + 0.5 * w * robot.dt
        unit = (float(np.cos(heading)), float(np.sin(heading)))
        v = min(v, real_speed_limit(lines_p[:n_obst], lines_d[:n_obst], unit, 1e-3),
                real_speed_limit(lines_p[n_obst:], lines_d[n_obst:], unit, 0.0))
        return (v, w)

    def _closest(self, nb: list[list[float]], dist: list[float]) -> list[list[float]]:
        """The max_neighbors closest rows within neighbor_dist, closest first (ties in list
        order): RVO2 looks at no others, and passing just those keeps ``do_step`` small."""
        near = [k for k, d in enumerate(dist) if d <= self.cfg.neighbor_dist_m]
        near.sort(key=dist.__getitem__)
        return [nb[k] for k in near[:self.cfg.max_neighbors]]

    def _orca_lines(self, pos: np.ndarray, vel: np.ndarray, nb: np.ndarray, radius: float
                    ) -> tuple[np.ndarray, np.ndarray, int]:
        """RVO2's ORCA lines of a robot at ``pos`` with neighbours ``nb`` (M, 4) (those that
        RVO2 looks at, ``_closest``), every disc of ``radius``: (points, directions, number
        of obstacle lines, which come first) as arrays."""
        pos = np.asarray(pos, dtype=float)
        nb = np.asarray(nb, dtype=float).reshape(-1, 4)
        dist = np.hypot(*(nb[:, :2] - pos).T).tolist()
        pts, dirs, n_obst = self._lines(pos.tolist(), np.asarray(vel, dtype=float).tolist(),
                                        self._closest(nb.tolist(), dist), radius)
        return (np.array(pts, dtype=float).reshape(-1, 2),
                np.array(dirs, dtype=float).reshape(-1, 2), n_obst)

    def _lines(self, pos: list[float], vel: list[float], nb: list[list[float]], radius: float
               ) -> tuple[list[tuple[float, float]], list[tuple[float, float]], int]:
        """``_orca_lines`` for neighbours already chosen, as lists of (x, y) floats."""
        sim = self.sim
        need = 1 + len(nb)
        while self._pool < need:
            sim.add_agent(self._park(self._pool))
            self._radii.append(None)
            self._pool += 1
        sim.set_agent_position(0, (pos[0], pos[1]))
        sim.set_agent_velocity(0, (vel[0], vel[1]))
        radii = self._radii
        if radii[0] != radius:
            sim.set_agent_radius(0, radius)
            radii[0] = radius
        for k, (x, y, vx, vy) in enumerate(nb, start=1):
            sim.set_agent_position(k, (x, y))
            sim.set_agent_velocity(k, (vx, vy))
            if radii[k] != radius:      # only do_step moves agents; radii stay as set
                sim.set_agent_radius(k, radius)
                radii[k] = radius
        for k in range(need, self._used):
            sim.set_agent_position(k, self._park(k))
            sim.set_agent_velocity(k, (0.0, 0.0))
        self._used = need
        sim.do_step()
        count = sim.get_agent_num_orca_lines(0)
        n_obst = count - sim.get_agent_num_agent_neighbors(0)
        pts, dirs = [], []
        for j in range(count):
            d, p = sim.get_agent_orca_line(0, j)
            dirs.append(d)
            pts.append(p)
        return pts, dirs, n_obst

    def _park(self, k: int) -> tuple[float, float]:
        return (_PARK + k * self._park_spacing, _PARK)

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


def real_speed_limit(points: np.ndarray, dirs: np.ndarray, unit: np.ndarray,
                     tolerance: float = 1e-3) -> float:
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
    """
    if len(points) == 0:
        return np.inf
    c0 = dirs[:, 0] * points[:, 1] - dirs[:, 1] * points[:, 0]     # det(d, p)
    c1 = dirs[:, 0] * unit[1] - dirs[:, 1] * unit[0]               # det(d, u)
    limit = (c0 <= 0.0) & (c1 < 0.0)
    if not np.any(limit):
        return np.inf
    return float(max(0.0, np.min((c0[limit] - tolerance) / c1[limit])))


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
        for i in np.nonzero(ok)[0]:
            nb = np.asarray(step.neighbours[i], dtype=float).reshape(-1, 4)
            if not np.all(np.isfinite(nb)):
                self.stats["stopped_bad_neighbours"] += 1
                ok[i] = False
                continue
            nb = neighbour_centres(nb, step.poses[i, :2], self.ctx.robot.radius)
            cmds[i] = self._robot_command(i, step, nb, self.tracking_error(wall_gap[i], nb,
                                                                           step.poses[i, :2]))
        cmds[~ok] = 0.0
        self.last_velocity[~ok] = 0.0
        return finalize_commands(cmds, step, self.ctx.robot)

    def preferred_velocity(self, position: np.ndarray, target: np.ndarray,
                           goal: np.ndarray) -> np.ndarray:
        """Towards the running target at v_max, slower within goal_slowdown_m of the goal."""
        robot = self.ctx.robot
        d = target - position
        dist = float(np.hypot(*d))
        if dist < 1e-9:
            return np.zeros(2)
        speed = robot.v_max
        if self.cfg.goal_slowdown_m > 0:
            to_goal = float(np.hypot(*(goal - position)))
            speed *= min(1.0, to_goal / self.cfg.goal_slowdown_m)
        return d / dist * speed

    def tracking_error(self, wall_gap: float, nb: np.ndarray, position: np.ndarray) -> float:
        """E for this robot now: the configured bound, shrunk so that the enlarged disc
        (r + margin + E) does not reach a wall or past half the gap to a neighbour."""
        cfg, r = self.cfg, self.ctx.robot.radius
        free = wall_gap - r - cfg.safety_margin_m
        if len(nb):
            d = float(np.min(np.hypot(*(nb[:, :2] - position).T)))
            free = min(free, 0.5 * (d - 2.0 * r) - cfg.safety_margin_m)
        return float(np.clip(free, cfg.min_tracking_error_m, cfg.tracking_error_m))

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

    def _robot_command(self, i: int, step: StepInput, nb: np.ndarray,
                       error: float) -> np.ndarray:
        cfg, robot = self.cfg, self.ctx.robot
        pose = step.poses[i]
        pos = pose[:2]
        pref = self.preferred_velocity(pos, step.targets[i], step.goals[i])
        lines_p, lines_d, n_obst = self._orca_lines(pos, self.last_velocity[i], nb,
                                                    robot.radius + cfg.safety_margin_m + error)
        poly_p, poly_d = nonholonomic.polygon_lines(self.allowed_polygon(error), float(pose[2]))
        points = np.vstack([poly_p, lines_p]) if len(lines_p) else poly_p
        dirs = np.vstack([poly_d, lines_d]) if len(lines_d) else poly_d
        u, feasible = linear_program.solve(points, dirs, len(poly_p) + n_obst, robot.v_max, pref)
        if not feasible:
            self.stats["infeasible"] += 1
        self.last_velocity[i] = u
        v, w = nonholonomic.holonomic_to_unicycle(u, float(pose[2]), cfg.tracking_time_s,
                                                  robot.w_max, robot.v_max)
        if np.hypot(*u) < 1e-3 and np.hypot(*pref) > 1e-3:
            # ORCA says "stay": turn in place towards where the robot wants to go.
            theta = float(np.angle(np.exp(1j * (np.arctan2(pref[1], pref[0]) - pose[2]))))
            v = 0.0
            w = theta / float(nonholonomic.tracking_time(theta, cfg.tracking_time_s,
                                                         robot.w_max))
        heading = float(pose[2]) + 0.5 * w * robot.dt
        unit = np.array([np.cos(heading), np.sin(heading)])
        v = min(v, real_speed_limit(lines_p[:n_obst], lines_d[:n_obst], unit, 1e-3),
                real_speed_limit(lines_p[n_obst:], lines_d[n_obst:], unit, 0.0))
        return np.array([v, w])

    def _orca_lines(self, pos: np.ndarray, vel: np.ndarray, nb: np.ndarray, radius: float
                    ) -> tuple[np.ndarray, np.ndarray, int]:
        """RVO2's ORCA lines of a robot at ``pos`` with neighbours ``nb``, every disc of
        ``radius``: (points, directions, number of obstacle lines, which come first)."""
        sim = self.sim
        # RVO2 looks at the max_neighbors closest agents within neighbor_dist only; passing
        # just those gives the same lines and keeps do_step small.
        d = np.hypot(*(nb[:, :2] - pos).T) if len(nb) else np.zeros(0)
        keep = np.nonzero(d <= self.cfg.neighbor_dist_m)[0]
        nb = nb[keep[np.argsort(d[keep], kind="stable")[:self.cfg.max_neighbors]]]
        need = 1 + len(nb)
        while self._pool < need:
            sim.add_agent(self._park(self._pool))
            self._pool += 1
        sim.set_agent_position(0, (float(pos[0]), float(pos[1])))
        sim.set_agent_velocity(0, (float(vel[0]), float(vel[1])))
        sim.set_agent_radius(0, radius)
        for k, (x, y, vx, vy) in enumerate(nb.tolist(), start=1):
            sim.set_agent_position(k, (float(x), float(y)))
            sim.set_agent_velocity(k, (float(vx), float(vy)))
            sim.set_agent_radius(k, radius)
        for k in range(need, self._used):
            sim.set_agent_position(k, self._park(k))
            sim.set_agent_velocity(k, (0.0, 0.0))
        self._used = need
        sim.do_step()
        count = sim.get_agent_num_orca_lines(0)
        n_obst = count - sim.get_agent_num_agent_neighbors(0)
        pts, dirs = np.zeros((count, 2)), np.zeros((count, 2))
        for j in range(count):
            (dx, dy), (px, py) = sim.get_agent_orca_line(0, j)
            dirs[j] = dx, dy
            pts[j] = px, py
        return pts, dirs, n_obst

    def _park(self, k: int) -> tuple[float, float]:
        return (_PARK + k * self._park_spacing, _PARK)

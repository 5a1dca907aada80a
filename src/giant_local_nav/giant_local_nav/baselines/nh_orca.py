"""NH-ORCA baseline: ORCA (RVO2 through ``pyrvo``) plus the non-holonomic extension.

Per robot and step:

1. Preferred velocity: towards the running target on the robot's own A* path at v_max,
   slowing linearly within ``goal_slowdown_m`` of the final goal.
2. ORCA half-planes from RVO2 for what THIS robot perceives: its own pose and last planned
   holonomic velocity, the neighbours of ``StepInput.neighbours`` (each taken as a robot of
   the same radius, reciprocally avoiding), the scenario's walls and round obstacles as
   polygons. Every radius is enlarged by the tracking error bound E (+ a safety margin).
3. ORCA's linear program (``linear_program``) with the allowed-holonomic-velocity polygon of
   the differential-drive robot (``nonholonomic``) as extra hard constraints.
4. The holonomic velocity mapped to (v, w) over the tracking time T. When ORCA leaves only
   (almost) zero velocity, the robot turns in place towards its preferred direction (turning
   never moves a disc robot, so it is always safe).

How RVO2 is used: one simulator holds the static obstacles (processed once per episode) and a
pool of agents. For robot i, agent 0 is robot i and agents 1..M its perceived neighbours;
unused pool agents are parked far apart outside everybody's neighbour range. After
``do_step`` only agent 0's ORCA lines are read (RVO2 pushes the obstacle lines first, then
exactly one line per agent neighbour). The pool is never cleared: ``clear_agents`` in pyrvo
0.4.3 frees the agents but leaves them in RVO2's k-d tree (use after free).

Unsafe input stops the robot: a non-finite pose, velocity or target, no path, or a NaN in
its neighbour list.
"""

from __future__ import annotations

import numpy as np
import pyrvo

from ..policy_api import EpisodeContext, StepInput, finalize_commands, usable_robots
from . import linear_program, nonholonomic
from .config import NhOrcaConfig, load_baseline_config
from .static_obstacles import obstacle_polygons

_PARK = 1.0e4          # parked pool agents sit at (_PARK + k * spacing, _PARK)


class NhOrcaPolicy:
    """NH-ORCA for N differential-drive robots (implements ``policy_api.Policy``)."""

    name = "nh-orca"

    def __init__(self, config: NhOrcaConfig | None = None) -> None:
        self.cfg = config or load_baseline_config().nh_orca
        self.ctx: EpisodeContext | None = None
        self.stats = {"stopped_bad_neighbours": 0, "infeasible": 0}

    # ------------------------------------------------------------------ episode
    def reset(self, context: EpisodeContext) -> None:
        """New episode: build the RVO2 obstacle set and clear all per-robot state."""
        cfg, robot = self.cfg, context.robot
        self.ctx = context
        self.radius = robot.radius + cfg.tracking_error_m + cfg.safety_margin_m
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
        self.polygon = nonholonomic.allowed_polygon(cfg.tracking_time_s, robot.w_max,
                                                    robot.v_max, cfg.tracking_error_m,
                                                    cfg.polygon_samples)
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
        for i in np.nonzero(ok)[0]:
            nb = np.asarray(step.neighbours[i], dtype=float).reshape(-1, 4)
            if not np.all(np.isfinite(nb)):
                self.stats["stopped_bad_neighbours"] += 1
                ok[i] = False
                continue
            cmds[i] = self._robot_command(i, step, nb)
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

    def _robot_command(self, i: int, step: StepInput, nb: np.ndarray) -> np.ndarray:
        cfg, robot = self.cfg, self.ctx.robot
        pose = step.poses[i]
        pos = pose[:2]
        pref = self.preferred_velocity(pos, step.targets[i], step.goals[i])
        lines_p, lines_d, n_obst = self._orca_lines(pos, self.last_velocity[i], nb)
        poly_p, poly_d = nonholonomic.polygon_lines(self.polygon, float(pose[2]))
        points = np.vstack([poly_p, lines_p]) if len(lines_p) else poly_p
        dirs = np.vstack([poly_d, lines_d]) if len(lines_d) else poly_d
        u, fail = linear_program.linear_program2(points, dirs, robot.v_max, pref)
        if fail < len(points):
            self.stats["infeasible"] += 1
            u = linear_program.linear_program3(points, dirs, len(poly_p) + n_obst, fail,
                                               robot.v_max, u)
        self.last_velocity[i] = u
        v, w = nonholonomic.holonomic_to_unicycle(u, float(pose[2]), cfg.tracking_time_s,
                                                  robot.w_max, robot.v_max)
        if np.hypot(*u) < 1e-3 and np.hypot(*pref) > 1e-3:
            # ORCA says "stay": turn in place towards where the robot wants to go.
            theta = float(np.angle(np.exp(1j * (np.arctan2(pref[1], pref[0]) - pose[2]))))
            v = 0.0
            w = theta / float(nonholonomic.tracking_time(theta, cfg.tracking_time_s,
                                                         robot.w_max))
        return np.array([v, w])

    def _orca_lines(self, pos: np.ndarray, vel: np.ndarray, nb: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, int]:
        """RVO2's ORCA lines of a robot at ``pos`` with neighbours ``nb``: (points, directions,
        number of obstacle lines, which come first)."""
        sim = self.sim
        need = 1 + len(nb)
        while self._pool < need:
            sim.add_agent(self._park(self._pool))
            self._pool += 1
        sim.set_agent_position(0, (float(pos[0]), float(pos[1])))
        sim.set_agent_velocity(0, (float(vel[0]), float(vel[1])))
        for k, (x, y, vx, vy) in enumerate(nb, start=1):
            sim.set_agent_position(k, (float(x), float(y)))
            sim.set_agent_velocity(k, (float(vx), float(vy)))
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

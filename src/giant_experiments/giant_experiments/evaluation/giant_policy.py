"""The GIANT policy (ONNX) behind the ``policy_api.Policy`` interface, for the harness.

It is the node's own core -- ``controller.LocalNavigator`` fed with what the node would
receive -- so an in-process evaluation measures what ``local_nav_node`` does on DDS. The
safety layer is not part of it: ``giant_eval --safety on`` puts ``safety.SafePolicy`` after
it, as after every other method.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from giant_local_nav.controller import LocalNavigator, Status
from giant_local_nav.lidar_layout import sim_scan_geometry
from giant_local_nav.models import resolve_model
from giant_local_nav.observation import ObservationConfig
from giant_local_nav.onnx_policy import OnnxPolicy
from giant_local_nav.params import local_nav_params
from giant_local_nav.policy_api import EpisodeContext, StepInput
from giant_local_nav.variants import BY_KEY, check_variant


class GiantPolicy:
    """``variant`` in giant / no_gp / no_gnn; ``model`` a path or None for the shipped one.

    After each ``act``, ``halted`` (N,) says which robots the navigator stopped on purpose
    (missing or stale input, no plan, at the goal, a failed policy call): the safety layer
    leaves those stopped (``safety.SafePolicy``)."""

    def __init__(self, variant: str = "giant", model: str | Path | None = None,
                 threads: int = 1, *, name: str | None = None) -> None:
        self.variant = check_variant(variant)
        self.name = name or BY_KEY[variant].method
        self.cfg = ObservationConfig.default()
        self.path = resolve_model(model, variant)
        self.onnx = OnnxPolicy(self.path, self.cfg, variant, threads=threads)
        # The no_gnn variant has no neighbour input: the harness then runs no trackers.
        self.uses_neighbours = BY_KEY[variant].uses_neighbours
        self.nav: LocalNavigator | None = None

    def reset(self, context: EpisodeContext) -> None:
        self.context = context
        self.nav = LocalNavigator.from_params(local_nav_params(), context.n_robots, self.onnx,
                                              self.cfg, self.variant, robot=context.robot,
                                              goal_tolerance=context.goal_tolerance)
        self.geometry = sim_scan_geometry(context.lidar)
        self._goals = np.full((context.n_robots, 2), np.nan)    # last goal given to nav
        self._plans: list[np.ndarray | None] = [None] * context.n_robots
        self.halted = np.zeros(context.n_robots, dtype=bool)

    def act(self, step: StepInput) -> np.ndarray:
        """Feed the ACTIVE robots' inputs to the navigator and step it once for them.

        Inactive robots (arrived, collided) get (0, 0) and are not fed at all: their inputs
        could only reach their own, never-used observation. Goals and plans are set only
        when they change (the same values again would change nothing in the navigator).
        """
        nav = self.nav
        assert nav is not None, "reset() before act()"
        t = float(step.time)
        a0, inc, rmin, rmax = self.geometry
        robots = np.flatnonzero(step.active)
        new_goal = ~np.all(np.asarray(step.goals, dtype=float) == self._goals, axis=1)
        for i in robots.tolist():
            nav.set_scan(i, step.scans[i], a0, inc, rmin, rmax, t)
            if np.all(np.isfinite(step.poses[i])) and np.all(np.isfinite(step.velocities[i])):
                nav.set_odom(i, step.poses[i], step.velocities[i], t)
            if new_goal[i]:
                nav.set_goal(i, step.goals[i])
                self._goals[i] = step.goals[i]
            if step.paths[i] is not self._plans[i]:
                nav.set_plan(i, step.paths[i])
                self._plans[i] = step.paths[i]
            nb = np.asarray(step.neighbours[i], dtype=float).reshape(-1, 4)
            ok = np.all(np.isfinite(nb), axis=1)
            nav.set_neighbours(i, nb[ok, :2], nb[ok, 2:], t)
        cmds = np.zeros((step.n, 2))
        self.halted = np.zeros(step.n, dtype=bool)
        if len(robots):
            cmds[robots], status = nav.step(robots.tolist(), t)
            self.halted[robots] = [s is not Status.OK for s in status]
        return cmds

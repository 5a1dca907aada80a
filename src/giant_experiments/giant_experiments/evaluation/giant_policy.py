"""The GIANT policy (ONNX) behind the ``policy_api.Policy`` interface, for the harness.

It is the node's own core -- ``controller.LocalNavigator`` fed with what the node would
receive -- so an in-process evaluation measures what ``local_nav_node`` does on DDS.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from giant_local_nav.controller import LocalNavigator
from giant_local_nav.lidar_layout import sim_scan_geometry
from giant_local_nav.models import resolve_model
from giant_local_nav.observation import ObservationConfig, input_names
from giant_local_nav.onnx_policy import OnnxPolicy
from giant_local_nav.params import local_nav_params
from giant_local_nav.policy_api import EpisodeContext, StepInput


class GiantPolicy:
    """``variant`` in giant / no_gp / no_gnn; ``model`` a path or None for the shipped one;
    ``shield``: apply local_nav.yaml's collision shield and deadlock recovery (as the node
    does) or neither (the policy alone)."""

    def __init__(self, variant: str = "giant", model: str | Path | None = None,
                 threads: int = 1, *, shield: bool = True, name: str | None = None) -> None:
        self.variant = variant
        self.name = name or {"giant": "giant", "no_gp": "giant-no-gp",
                             "no_gnn": "giant-no-gnn"}[variant]
        lp = local_nav_params()
        self.use_shield = shield and lp.shield
        # what a stored result depends on besides the model (runner.model_fingerprint)
        self.settings = (f"shield={lp.shield_margin_m:g}m/{lp.shield_horizon_s:g}s"
                         if self.use_shield else "shield=off")
        self.use_recovery = self.use_shield and lp.recovery
        if self.use_recovery:
            self.settings += (f",recovery={list(lp.patience_s)}/{lp.retreat_speed:g}/"
                              f"{lp.retreat_s:g}/{list(lp.wait_s)}/draws=seed+name/"
                              f"progress={lp.progress_s:g}s,{lp.progress_radius_m:g}m")
        self.cfg = ObservationConfig.default()
        self.path = resolve_model(model, variant)
        self.onnx = OnnxPolicy(self.path, self.cfg, variant, threads=threads)
        # The no_gnn variant has no neighbour input: the harness then runs no trackers.
        self.uses_neighbours = "nodes" in input_names(variant)
        self.nav: LocalNavigator | None = None

    def reset(self, context: EpisodeContext) -> None:
        lp = local_nav_params()
        self.context = context
        self.nav = LocalNavigator(context.n_robots, self.onnx, self.cfg, self.variant,
                                  goal_tolerance=lp.stop_distance(context.goal_tolerance),
                                  stale_timeout_s=lp.stale_timeout_s,
                                  goal_hysteresis=lp.goal_hysteresis_m,
                                  v_max=context.robot.v_max, w_max=context.robot.w_max,
                                  shield=(lp.collision_shield(context.robot.radius)
                                          if self.use_shield else None),
                                  recovery=(lp.deadlock_recovery(context.n_robots,
                                                                 seed=context.seed)
                                            if self.use_recovery else None))
        self.geometry = sim_scan_geometry(context.lidar)
        self._goals = np.full((context.n_robots, 2), np.nan)    # last goal given to nav
        self._plans: list[np.ndarray | None] = [None] * context.n_robots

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
        if len(robots):
            cmds[robots], _ = nav.step(robots.tolist(), t)
        return cmds

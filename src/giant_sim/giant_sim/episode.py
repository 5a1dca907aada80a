"""Running one in-process episode of a World with a controller, recording what happened.

The demo and the tests use it; the evaluation harness (giant_local_nav) adds the paper's
metrics on top. Outcome per robot: arrived (success), collided, or stuck (neither before
the time limit).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from giant_sim.world import ACTIVE, ARRIVED, COLLIDED, Observation, World

Controller = Callable[[Observation, World], np.ndarray]


@dataclass
class EpisodeRecord:
    """Trajectory (T+1, N, 3), statuses (T+1, N), final status and event times."""

    trajectory: np.ndarray
    statuses: np.ndarray
    status: np.ndarray
    event_time: np.ndarray
    time: float
    extra: dict = field(default_factory=dict)

    def summary(self) -> dict:
        n = len(self.status)
        return {
            "robots": int(n),
            "success_rate": float(np.mean(self.status == ARRIVED)),
            "collision_rate": float(np.mean(self.status == COLLIDED)),
            "stuck_rate": float(np.mean(self.status == ACTIVE)),
            "mean_arrival_time_s": (
                round(float(np.nanmean(self.event_time[self.status == ARRIVED])), 3)
                if np.any(self.status == ARRIVED) else None),
            "episode_time_s": round(float(self.time), 3),
        }


def run_episode(world: World, controller: Controller, max_time_s: float | None = None
                ) -> EpisodeRecord:
    """Step ``world`` with ``controller(observation, world)`` until done or the time limit."""
    limit = world.params.episode.max_time_s if max_time_s is None else max_time_s
    traj = [world.poses.copy()]
    stats = [world.status.copy()]
    while not world.done and world.time < limit - 1e-9:
        world.step(controller(world.observe(), world))
        traj.append(world.poses.copy())
        stats.append(world.status.copy())
    return EpisodeRecord(np.asarray(traj), np.asarray(stats), world.status.copy(),
                         world.event_time.copy(), world.time)

"""Scoring bringup episodes from the simulator's ground truth, and writing the results.

The definitions are those of the in-process evaluation (``giant_eval``):
:func:`giant_experiments.evaluation.metrics.robot_records` turns final statuses, event times,
speeds and A* lengths into per-robot records, and ``aggregate`` into rates. The simulator
does not send every step's speeds; it sends each robot's number of travelled steps and the
sum of its |v| over them (``/episode_status``), which give the same mean speed; that mean is
handed to ``robot_records`` as a one-step speed series. The A* reference lengths come from
``evaluation.harness.plan_paths`` on the same scenario and seed, exactly as giant_eval
computes them. Everything written is written atomically, with a provenance stamp (CPU,
date, commit, command: :func:`giant_common.provenance.stamp`) taken at each write, so a
file left by an interrupted run still says where and from which code it came.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from giant_common.atomic import write_json
from giant_common.provenance import stamp
from giant_common.robot import shared_params
from giant_experiments.evaluation.harness import plan_paths
from giant_experiments.evaluation.metrics import (
    RobotRecord,
    aggregate,
    bootstrap_intervals,
    robot_records,
)
from giant_sim.episode_status import EpisodeStatus
from giant_sim.render import render_gif, render_png
from giant_sim.scenarios import Scenario

COMPLETE, INTERRUPTED, FAILED = "complete", "interrupted", "failed"


@dataclass
class EpisodeResult:
    """One bringup episode: its outcome over DDS, scored like giant_eval."""

    index: int
    seed: int
    outcome: str = FAILED                 # complete | interrupted | failed
    records: list[RobotRecord] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    final: EpisodeStatus | None = None
    trajectory: np.ndarray | None = None  # (T+1, N, 3)
    statuses: np.ndarray | None = None    # (T+1, N)
    plans: list[np.ndarray] = field(default_factory=list)
    goal_distance: np.ndarray | None = None   # (N,) true final distance to the goal, m
    ready_s: float | None = None
    wall_s: float | None = None
    error: str = ""

    def to_dict(self) -> dict:
        f = self.final
        return {"episode": self.index, "seed": self.seed, "outcome": self.outcome,
                **self.summary,
                "sim_time_s": None if f is None else round(f.time, 3),
                "steps": None if f is None else f.steps,
                "lockstep_timeouts": None if f is None else f.lockstep_timeouts,
                "rejected_commands": None if f is None else f.rejected_commands,
                "ready_s": None if self.ready_s is None else round(self.ready_s, 3),
                "wall_s": None if self.wall_s is None else round(self.wall_s, 3),
                "error": self.error,
                "robots_detail": [
                    {**r.to_dict(), **({} if self.goal_distance is None else
                                       {"final_goal_distance_m": round(float(d), 4)})}
                    for r, d in zip(self.records, self._distances(), strict=True)]}

    def _distances(self) -> list:
        if self.goal_distance is None:
            return [None] * len(self.records)
        return list(self.goal_distance)


def time_limit(max_time_s: float) -> float:
    """The episode limit: the configured one, or robot.yaml's ``episode.max_time_s``."""
    return float(max_time_s) or shared_params().episode.max_time_s


def score(final: EpisodeStatus, sc: Scenario, max_time_s: float) -> list[RobotRecord]:
    """Per-robot records of an episode's final ground truth (see the module docstring)."""
    if final.n != sc.n:
        raise ValueError(f"/episode_status has {final.n} robots, the scenario {sc.n}")
    _, lengths = plan_paths(sc)
    speeds = final.mean_speeds()[None, :]
    travelling = (final.travel_steps > 0)[None, :]
    return robot_records(final.status, final.event_time, speeds, travelling, lengths,
                         time_limit(max_time_s))


def summary_of(episodes: list[EpisodeResult]) -> dict:
    """Aggregate metrics over the complete episodes (as giant_eval's rows), each with its 95 %
    bootstrap interval over episodes (degenerate with one episode)."""
    done = [e for e in episodes if e.outcome == COMPLETE]
    recs = [r for e in done for r in e.records]
    return {"episodes": len(done), **aggregate(recs),
            **bootstrap_intervals([e.records for e in done])}


def render(result: EpisodeResult, sc: Scenario, png: Path | None, gif: Path | None) -> dict:
    """Picture and animation of one episode; returns the paths written."""
    out: dict[str, str] = {}
    if result.trajectory is None or len(result.trajectory) == 0:
        return out
    radius = shared_params().robot.radius
    final_status = None if result.statuses is None else result.statuses[-1]
    if png is not None:
        out["picture"] = str(render_png(png, sc.geometry, result.trajectory, sc.goals, radius,
                                        final_status, paths=result.plans))
    if gif is not None and len(result.trajectory) > 1:
        out["animation"] = str(render_gif(gif, sc.geometry, result.trajectory, sc.goals, radius,
                                          result.statuses))
    return out


def write_results(path: Path, document: dict) -> Path:
    return write_json(path, {**document, "provenance": stamp()})

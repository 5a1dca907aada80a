"""When a robot needs a new plan: the rule planner_node applies on every odometry message.

It lives here, without rclpy, so that the evaluation harness replans its episodes exactly as
the deployed planner_node does (``giant_experiments.evaluation.harness``): a robot that the
crowd pushed off its path gets a new one from where it stands instead of chasing the old one.
"""

from __future__ import annotations

import math

import numpy as np


def distance_to_path(xy: tuple[float, float] | np.ndarray, points: np.ndarray) -> float:
    """Distance from a point to the polyline ``points`` (N, 2).

    Per coordinate column: the same elementwise operations as on (N - 1, 2) rows (a sum of
    two terms is exact in either order), with fewer numpy calls, since this runs for every
    robot at every step."""
    points = np.asarray(points, dtype=float)
    x, y = float(xy[0]), float(xy[1])
    if len(points) == 1:
        return float(np.hypot(x - points[0, 0], y - points[0, 1]))
    ax, ay = points[:-1, 0], points[:-1, 1]
    ex, ey = points[1:, 0] - ax, points[1:, 1] - ay
    den = ex * ex + ey * ey
    t = np.clip(((x - ax) * ex + (y - ay) * ey) / np.maximum(den, 1e-18), 0, 1)
    with np.errstate(over="ignore", invalid="ignore"):   # an absurd 1e200 m pose: inf
        dx = ax + t * ex - x
        dy = ay + t * ey - y
        return float(np.sqrt(np.min(dx * dx + dy * dy)))


def replan_due(attempted: bool, plan: np.ndarray | None, position: tuple[float, float],
               since_last_s: float, distance: float, min_interval: float) -> bool:
    """Whether to plan now for a robot with a goal.

    ``attempted``: a plan was tried for the current goal; ``plan``: the current one (None
    after a failure); ``since_last_s``: time since the last attempt (negative: the clock went
    back, e.g. a restarted simulator, which makes every robot due); ``distance`` and
    ``min_interval``: planner.yaml ``replan.*`` (distance 0 = never replan on deviation).
    A first attempt is always due; a failed plan is retried, and a robot farther than
    ``distance`` from its plan is replanned, at most once per ``min_interval``.
    """
    if not attempted:
        return True
    due = since_last_s >= min_interval or since_last_s < 0.0 or math.isnan(since_last_s)
    if not due:
        return False
    if plan is None or len(plan) == 0:
        return True
    return distance > 0 and distance_to_path(position, plan) > distance

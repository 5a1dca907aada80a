"""A simple built-in goal-seeking controller, for the headless demo and for exercising the
simulator and tracker without a learned policy.

A potential field on the LiDAR: attraction to the goal, repulsion from every return closer
than ``influence``, and a bias to the right when something is close (so two robots meeting
head-on pass each other instead of deadlocking). Speed drops with the clearance ahead. It
does no prediction: a plumbing baseline, not a navigation method.
"""

from __future__ import annotations

import numpy as np
from giant_common.kinematics import wrap_angle
from giant_common.robot import RobotParams


def goal_seeking(poses: np.ndarray, goals: np.ndarray, scans: np.ndarray,
                 beam_angles: np.ndarray, robot: RobotParams, *, k_turn: float = 2.0,
                 influence: float = 1.2, k_rep: float = 0.6, right_bias: float = 0.6,
                 stop_dist: float = 0.35, slow_dist: float = 1.0) -> np.ndarray:
    """(N, 2) commands (v, w) from poses (N, 3), goals (N, 2) and scans (N, beams)."""
    d = goals - poses[:, :2]
    dist = np.linalg.norm(d, axis=1)
    g = np.arctan2(d[:, 1], d[:, 0]) - poses[:, 2]          # goal bearing, robot frame
    r = np.asarray(scans, dtype=float)
    push = np.where(r < influence, (1.0 / np.maximum(r, 1e-3) - 1.0 / influence), 0.0)
    fx = np.cos(g) - k_rep * np.sum(push * np.cos(beam_angles), axis=1) / len(beam_angles) * 10
    fy = np.sin(g) - k_rep * np.sum(push * np.sin(beam_angles), axis=1) / len(beam_angles) * 10
    close = np.clip((influence - r.min(axis=1)) / influence, 0.0, 1.0)
    err = wrap_angle(np.arctan2(fy, fx) - right_bias * close)
    w = np.clip(k_turn * err, -robot.w_max, robot.w_max)
    ahead = np.abs(beam_angles) < 0.6
    front = r[:, ahead].min(axis=1) if np.any(ahead) else np.full(len(poses), np.inf)
    brake = np.clip((front - stop_dist) / (slow_dist - stop_dist), 0.0, 1.0)
    v = robot.v_max * np.clip(np.cos(err), 0.0, 1.0) ** 2 * np.maximum(brake, 0.0)
    v = v * np.clip(dist / 0.5, 0.2, 1.0)
    return np.column_stack([np.clip(v, robot.v_min, robot.v_max), w])

"""The paper's reward (eq. 4-6), vectorised over robots.

r = r_goal on arrival, r_collision on contact, otherwise r_social + r_progress, with
r_social = r_s (PS - d_min) / PS when the nearest other robot's surface is closer than PS,
and r_progress = r_p (|p_{t-1} - g_t| - |p_t - g_t|): progress toward the running target
g_t that the robot was shown when it chose its action (the same point for both distances,
so a target that jumps ahead along the path gives no reward spike).
"""

from __future__ import annotations

import numpy as np

from .config import RewardConfig


def social_distance(positions: np.ndarray, present: np.ndarray, radius: float) -> np.ndarray:
    """(W, N) surface distance to the nearest other present robot of the same world (inf)."""
    d = np.linalg.norm(positions[:, :, None] - positions[:, None, :], axis=-1) - 2 * radius
    ok = present[:, None, :] & present[:, :, None]
    n = positions.shape[1]
    ok &= ~np.eye(n, dtype=bool)[None]
    return np.where(ok, d, np.inf).min(axis=2) if n > 1 else np.full(present.shape, np.inf)


def reward(cfg: RewardConfig, arrived: np.ndarray, collided: np.ndarray,
           prev_pos: np.ndarray, pos: np.ndarray, target: np.ndarray,
           d_min: np.ndarray) -> np.ndarray:
    """Per-robot reward for one step (arrays broadcast over robots)."""
    progress = cfg.progress * (np.linalg.norm(prev_pos - target, axis=-1)
                               - np.linalg.norm(pos - target, axis=-1))
    ps = cfg.personal_space
    social = np.where(d_min < ps, cfg.social * (ps - np.maximum(d_min, 0.0)) / ps, 0.0)
    r = np.where(collided, cfg.collision, np.where(arrived, cfg.goal, social + progress))
    return r.astype(np.float32)

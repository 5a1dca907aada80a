"""The paper's reward (eq. 4-6), vectorised over robots.

r = r_goal on arrival, r_collision on contact, otherwise r_social + r_progress (+ ours,
off by default: r_static, the same shape as r_social for the nearest wall), with
r_social = r_s (PS - d_min) / PS when the nearest other robot's surface is closer than PS,
and r_progress = r_p (|p_{t-1} - g_t| - |p_t - g_t|): progress toward the running target
g_t that the robot was shown when it chose its action (the same point for both distances,
so a target that jumps ahead along the path gives no reward spike).

``drl_nav_reward`` is the DRL-Nav baseline's (Long et al. 2018, eq. 4-6; ``config/drl_nav.yaml``):
the same progress term toward the same running target, +goal on arrival, +collision on
contact (terms added, as in that paper) and +rotation * |w| when |w| > rotation_threshold.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from giant_experiments.training.config import RewardConfig

if TYPE_CHECKING:
    from giant_experiments.baselines.drl_nav import DrlNavRewardParams


def social_distance(positions: np.ndarray, present: np.ndarray, radius: float) -> np.ndarray:
    """(W, N) surface distance to the nearest other present robot of the same world (inf)."""
    d = np.linalg.norm(positions[:, :, None] - positions[:, None, :], axis=-1) - 2 * radius
    ok = present[:, None, :] & present[:, :, None]
    n = positions.shape[1]
    ok &= ~np.eye(n, dtype=bool)[None]
    return np.where(ok, d, np.inf).min(axis=2) if n > 1 else np.full(present.shape, np.inf)


def reward(cfg: RewardConfig, arrived: np.ndarray, collided: np.ndarray,
           prev_pos: np.ndarray, pos: np.ndarray, target: np.ndarray,
           d_min: np.ndarray, d_static: np.ndarray | None = None) -> np.ndarray:
    """Per-robot reward for one step (arrays broadcast over robots). ``d_static``: surface
    distance to the nearest wall or obstacle, for the optional ``static`` term (ours: the
    collision penalty alone is a rare event near walls, this is its dense neighbour)."""
    progress = _progress(cfg.progress, prev_pos, pos, target)
    shaped = _near(cfg.social, cfg.personal_space, d_min) + progress
    if cfg.static and d_static is not None:
        shaped = shaped + _near(cfg.static, cfg.static_margin, d_static)
    r = np.where(collided, cfg.collision, np.where(arrived, cfg.goal, shaped))
    return r.astype(np.float32)


def _near(weight: float, margin: float, d: np.ndarray) -> np.ndarray:
    """weight x (margin - d) / margin inside ``margin``, else 0."""
    return np.where(d < margin, weight * (margin - np.maximum(d, 0.0)) / margin, 0.0)


def _progress(weight: float, prev_pos: np.ndarray, pos: np.ndarray,
              target: np.ndarray) -> np.ndarray:
    """weight x the decrease of the distance to ``target`` over the step."""
    return weight * (np.linalg.norm(prev_pos - target, axis=-1)
                     - np.linalg.norm(pos - target, axis=-1))


def drl_nav_reward(cfg: DrlNavRewardParams, arrived: np.ndarray, collided: np.ndarray,
                   prev_pos: np.ndarray, pos: np.ndarray, target: np.ndarray,
                   w: np.ndarray) -> np.ndarray:
    """DRL-Nav's per-robot reward for one step: ``w`` is the executed turn rate (rad/s)."""
    goal = np.where(arrived, cfg.goal, _progress(cfg.progress, prev_pos, pos, target))
    collision = np.where(collided, cfg.collision, 0.0)
    w = np.abs(w)
    rotation = np.where(w > cfg.rotation_threshold, cfg.rotation * w, 0.0)
    return (goal + collision + rotation).astype(np.float32)

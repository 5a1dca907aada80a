"""The paper's observation noise, applied to what robots observe and never to ground truth.

LiDAR: Gaussian with a standard deviation of 3.5 % of the true range, on beams that return
(a no-return beam stays at max range, as a real sensor reports nothing there). Position and
velocity: uniform in +-0.1 m and +-0.1 m/s ("+-" in the paper reads as a bound, so uniform).
"""

from __future__ import annotations

import numpy as np
from giant_common.robot import NoiseParams


class NoiseModel:
    """Seeded, switchable noise; ``enabled=False`` returns inputs unchanged (copies)."""

    def __init__(self, params: NoiseParams, rng: np.random.Generator, enabled: bool = True):
        self.params = params
        self.rng = rng
        self.enabled = enabled

    def lidar(self, ranges: np.ndarray, range_max: float) -> np.ndarray:
        """Noisy copy of ranges; values stay in [0, range_max]."""
        r = np.array(ranges, dtype=float)
        if not self.enabled or self.params.lidar_sigma_frac <= 0:
            return r
        hit = r < range_max
        noisy = r * (1.0 + self.params.lidar_sigma_frac * self.rng.standard_normal(r.shape))
        return np.where(hit, np.clip(noisy, 0.0, range_max), r)

    def position(self, xy: np.ndarray) -> np.ndarray:
        """Noisy copy of positions (..., 2)."""
        p = np.array(xy, dtype=float)
        if self.enabled and self.params.position_m > 0:
            p += self.rng.uniform(-self.params.position_m, self.params.position_m, p.shape)
        return p

    def velocity(self, vel: np.ndarray) -> np.ndarray:
        """Noisy copy of velocities (..., k)."""
        v = np.array(vel, dtype=float)
        if self.enabled and self.params.velocity_mps > 0:
            v += self.rng.uniform(-self.params.velocity_mps, self.params.velocity_mps, v.shape)
        return v

"""Exact synthetic LiDAR scans of discs and wall segments, for tests and offline tuning.

giant_tracker depends on no simulator, yet its behaviour has to be checked against a
reference: here every beam is intersected analytically with every disc and segment (fine
for the handful of objects a test needs), so the expected answer is known exactly.
"""

from __future__ import annotations

import math

import numpy as np

from giant_tracker.scan import Scan


def full_circle_layout(beams: int) -> tuple[float, float]:
    """(angle_min, angle_increment) of a 360-degree scanner (REP 117 / the simulator's)."""
    return -math.pi, 2.0 * math.pi / beams


def ray_ranges(pose: np.ndarray, angles: np.ndarray, range_max: float,
               discs: np.ndarray | None = None, segments: np.ndarray | None = None
               ) -> np.ndarray:
    """Ranges along ``angles`` (relative to the heading) from ``pose`` (x, y, heading).

    discs: (D, 3) x, y, r; segments: (S, 4) x1, y1, x2, y2. Beams without a hit read
    ``range_max``.
    """
    a = pose[2] + np.asarray(angles, dtype=float)
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    o = np.asarray(pose[:2], dtype=float)
    out = np.full(len(a), float(range_max))
    if discs is not None and len(discs):
        c = np.asarray(discs, dtype=float).reshape(-1, 3)
        oc = c[:, :2] - o                                # (D, 2) sensor -> centre
        along = d @ oc.T                                 # (B, D)
        perp2 = np.sum(oc ** 2, axis=1)[None, :] - along ** 2
        disc = c[None, :, 2] ** 2 - perp2
        t = along - np.sqrt(np.maximum(disc, 0.0))
        t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
        out = np.minimum(out, t.min(axis=1))
    if segments is not None and len(segments):
        s = np.asarray(segments, dtype=float).reshape(-1, 4)
        p, e = s[:, :2] - o, s[:, 2:] - s[:, :2]
        den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
        safe = np.where(np.abs(den) > 1e-12, den, 1.0)
        t = (p[None, :, 0] * e[None, :, 1] - p[None, :, 1] * e[None, :, 0]) / safe
        u = (p[None, :, 0] * d[:, None, 1] - p[None, :, 1] * d[:, None, 0]) / safe
        ok = (np.abs(den) > 1e-12) & (t > 0.0) & (u >= 0.0) & (u <= 1.0)
        out = np.minimum(out, np.where(ok, t, np.inf).min(axis=1))
    return np.minimum(out, range_max)


def synthetic_scan(pose: np.ndarray, beams: int = 120, range_max: float = 3.5,
                   discs: np.ndarray | None = None, segments: np.ndarray | None = None,
                   sigma_frac: float = 0.0, rng: np.random.Generator | None = None,
                   no_return: float | None = None) -> Scan:
    """A 360-degree scan; Gaussian range noise of ``sigma_frac`` x range on returns.

    Beams without a return read ``no_return`` (default ``range_max``, as the simulator;
    pass ``math.inf`` for REP 117).
    """
    a0, inc = full_circle_layout(beams)
    angles = a0 + inc * np.arange(beams)
    r = ray_ranges(np.asarray(pose, dtype=float), angles, range_max, discs, segments)
    hit = r < range_max
    if sigma_frac > 0.0:
        g = rng if rng is not None else np.random.default_rng(0)
        noisy = r * (1.0 + sigma_frac * g.standard_normal(len(r)))
        r = np.where(hit, np.clip(noisy, 0.0, range_max), r)
    if no_return is not None:
        r = np.where(hit, r, no_return)
    return Scan(r, a0, inc, 0.0, range_max)


def occupancy_from_segments(segments: np.ndarray, discs: np.ndarray,
                            bounds: tuple[float, float, float, float], resolution: float
                            ) -> tuple[np.ndarray, tuple[float, float]]:
    """A ROS-layout occupancy grid (H, W) int8 (0 free, 100 occupied) of walls and discs,
    and its origin; cells within half a cell of a surface are occupied."""
    xmin, ymin, xmax, ymax = bounds
    w = int(math.ceil((xmax - xmin) / resolution))
    h = int(math.ceil((ymax - ymin) / resolution))
    cx = xmin + (np.arange(w) + 0.5) * resolution
    cy = ymin + (np.arange(h) + 0.5) * resolution
    X, Y = np.meshgrid(cx, cy)
    P = np.stack([X.ravel(), Y.ravel()], axis=1)
    dmin = np.full(len(P), np.inf)
    for x1, y1, x2, y2 in np.asarray(segments, dtype=float).reshape(-1, 4):
        a, b = np.array([x1, y1]), np.array([x2, y2])
        ab = b - a
        t = np.clip((P - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        dmin = np.minimum(dmin, np.linalg.norm(P - (a + t[:, None] * ab), axis=1))
    for x, y, r in np.asarray(discs, dtype=float).reshape(-1, 3):
        dmin = np.minimum(dmin, np.abs(np.linalg.norm(P - [x, y], axis=1) - r))
    grid = np.where(dmin <= 0.5 * resolution * math.sqrt(2.0), 100, 0).astype(np.int8)
    return grid.reshape(h, w), (xmin, ymin)

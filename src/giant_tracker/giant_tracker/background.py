"""The static background a scan is compared with: a known occupancy grid or static returns
accumulated over time, plus the ICP test that decides whether a cluster is background.

Both kinds answer one question, :meth:`nearest`: for each world point, the distance to the
nearest static surface and that surface point (the ICP correspondence). For a map this is a
precomputed distance transform, so a scan costs one array lookup; without a map, a rolling
grid of decayed hit counts is searched in a small neighbourhood.

The coarse static/dynamic decision of Wang, Posner and Newman (IJRR 2015) aligns a cluster
with the background by ICP with outlier rejection: a piece of wall seen through a slightly
wrong ego pose does not sit on the map, but a small rigid correction puts it there, whereas
no small correction makes a robot's arc coincide with the map.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import distance_transform_edt

from giant_tracker.vec import clip, norm


class MapBackground:
    """A static occupancy grid (ROS OccupancyGrid layout: row 0 at ``origin[1]``).

    data: (H, W) occupancy in [0, 100] (-1 unknown); cells >= ``occupied_threshold`` are
    static. resolution: metres per cell. origin: world (x, y) of the corner of cell (0, 0).
    """

    def __init__(self, data: np.ndarray, resolution: float, origin: tuple[float, float],
                 occupied_threshold: int = 50) -> None:
        grid = np.asarray(data)
        if grid.ndim != 2 or grid.size == 0:
            raise ValueError(f"map data: must be a non-empty 2-D array, got shape {grid.shape}")
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f"map resolution: must be > 0, got {resolution}")
        org = np.asarray(origin, dtype=float).reshape(-1)
        if org.size < 2 or not np.all(np.isfinite(org[:2])):
            raise ValueError(f"map origin: must be finite (x, y), got {origin}")
        self.resolution = float(resolution)
        self.origin = org[:2].copy()
        self.shape = grid.shape
        occ = grid >= occupied_threshold
        self.empty = not occ.any()
        if self.empty:
            self._corr = None
            return
        _, (iy, ix) = distance_transform_edt(~occ, return_indices=True)
        # World coordinates of the centre of the nearest occupied cell, per cell (i, j) at
        # row i * W + j: a flat table, gathered with take (cheaper than 2-D indexing).
        self._corr = np.stack([self.origin[0] + (ix + 0.5) * self.resolution,
                               self.origin[1] + (iy + 0.5) * self.resolution],
                              axis=-1).reshape(-1, 2)

    def nearest(self, xy: np.ndarray, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(distance to the nearest occupied cell's surface (M,), its centre (M, 2)).

        A point outside the grid uses the correspondence of the border cell nearest to it
        (maps often end right at their outer walls, and noise puts returns beyond them); a
        map without occupied cells gives inf and NaN.
        """
        m = len(xy)
        if self.empty or m == 0:
            return np.full(m, np.inf), np.full((m, 2), np.nan)
        h, w = self.shape
        # Clipped before the cast: a point 1e30 m away (garbage odometry) is just "outside".
        ij = clip(np.floor((xy - self.origin) / self.resolution), -1.0,
                  float(max(h, w))).astype(np.int64)
        corr = self._corr.take(clip(ij[:, 1], 0, h - 1) * w + clip(ij[:, 0], 0, w - 1), axis=0)
        # Distance to the cell's surface rather than its centre: cells have a size.
        dist = np.maximum(norm(xy - corr, axis=1) - 0.5 * self.resolution, 0.0)
        return dist, corr


class AccumulatedBackground:
    """Static returns and observed free space accumulated without a map, in a rolling grid.

    Each cell holds a hit count that halves every ``half_life_s``; a cell whose decayed
    count reaches ``min_hits`` is static. Each cell also counts how often a beam went
    through it (free space): a return landing where beams used to pass, and where nothing
    static was ever seen, can only come from something that moved there -- the evidence
    that tells a robot from a piece of wall without a map. The grid (``size_m`` a side) is
    re-centred on the robot when it nears an edge, so memory stays bounded however far the
    robot drives.
    """

    _NEIGHBOURHOOD = 2  # cells searched either side of a point's cell

    def __init__(self, resolution: float, min_hits: float, half_life_s: float,
                 size_m: float) -> None:
        self.resolution = resolution
        self.min_hits = min_hits
        self.decay = math.log(2.0) / half_life_s
        self.n = max(int(math.ceil(size_m / resolution)), 8)
        # The four grids exist only while accumulating (origin set): see ``clear``.
        self.hits = self.stamp = self.free = self.free_stamp = np.zeros((0, 0))
        self.origin: np.ndarray | None = None
        k = np.arange(-self._NEIGHBOURHOOD, self._NEIGHBOURHOOD + 1)
        self._offsets = np.stack(np.meshgrid(k, k, indexing="ij"), -1).reshape(-1, 2)

    def clear(self) -> None:
        """Forget everything (after an odometry reset the old frame is meaningless).

        The grids (four per robot, megabytes at the defaults) are dropped, not zeroed, and
        allocated again only when accumulation restarts: a tracker that has a map never
        holds them after its first reset, whereas zeroing them in place would make every
        robot's grids resident at each simulator restart.
        """
        self.hits = self.stamp = self.free = self.free_stamp = np.zeros((0, 0))
        self.origin = None

    def recentre(self, centre: np.ndarray) -> None:
        """Make sure ``centre`` lies in the middle half of the grid, shifting it if needed."""
        half = 0.5 * self.n * self.resolution
        if self.origin is None:
            self.origin = np.floor((centre - half) / self.resolution) * self.resolution
            shape = (self.n, self.n)
            self.hits, self.free = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
            self.stamp, self.free_stamp = np.zeros(shape), np.zeros(shape)
            return
        rel = (centre - self.origin) / self.resolution
        if np.all(rel > 0.25 * self.n) and np.all(rel < 0.75 * self.n):
            return
        new = np.floor((centre - half) / self.resolution) * self.resolution
        shift = np.round((self.origin - new) / self.resolution).astype(int)
        sx, sy = shift
        src = (slice(max(0, -sx), min(self.n, self.n - sx)),
               slice(max(0, -sy), min(self.n, self.n - sy)))
        dst = (slice(max(0, sx), min(self.n, self.n + sx)),
               slice(max(0, sy), min(self.n, self.n + sy)))
        for name in ("hits", "stamp", "free", "free_stamp"):
            old = getattr(self, name)
            moved = np.zeros_like(old)
            moved[dst] = old[src]
            setattr(self, name, moved)
        self.origin = new

    def _cells(self, xy: np.ndarray) -> np.ndarray:
        return np.floor((xy - self.origin) / self.resolution).astype(np.int64)

    def add(self, xy: np.ndarray, t: float) -> None:
        """Count one hit (per scan) in the cell of every point."""
        if self.origin is None or len(xy) == 0:
            return
        ij = self._cells(xy)
        ok = np.all((ij >= 0) & (ij < self.n), axis=1)
        flat = np.unique(ij[ok, 0] * self.n + ij[ok, 1])
        i, j = np.divmod(flat, self.n)
        self.hits[i, j] = self.hits[i, j] * np.exp(-self.decay * (t - self.stamp[i, j])) + 1.0
        self.stamp[i, j] = t

    def mark_free(self, origin: np.ndarray, dirs: np.ndarray, ends: np.ndarray, t: float) -> None:
        """Count one free observation (per scan) in every cell the beams crossed: from the
        sensor ``origin`` along unit ``dirs`` (B, 2) up to distances ``ends`` (B,)."""
        if self.origin is None or len(dirs) == 0:
            return
        step = 0.7 * self.resolution
        k = int(math.ceil(max(float(ends.max()), 0.0) / step))
        if k <= 0:
            return
        s = step * (np.arange(k) + 0.5)
        inside = s[None, :] < ends[:, None]
        pts = origin + (s[None, :, None] * dirs[:, None, :])[inside]
        ij = self._cells(pts)
        ok = np.all((ij >= 0) & (ij < self.n), axis=1)
        flat = np.unique(ij[ok, 0] * self.n + ij[ok, 1])
        i, j = np.divmod(flat, self.n)
        decay = np.exp(-self.decay * (t - self.free_stamp[i, j]))
        self.free[i, j] = self.free[i, j] * decay + 1.0
        self.free_stamp[i, j] = t

    def seen_free(self, xy: np.ndarray, t: float, min_free: float, max_hits: float
                  ) -> np.ndarray:
        """Boolean (M,): each point's cell and its eight neighbours were seen free
        ``min_free`` times (decayed) and hold fewer than ``max_hits`` static hits --
        something moved into open space.

        The neighbourhood matters: walls are thin, and beams passing round the end of one
        mark the cells just behind it free; a noisy return on the wall's near face may land
        in such a cell, but its neighbours on the near face were never seen free.
        """
        if self.origin is None or len(xy) == 0:
            return np.zeros(len(xy), dtype=bool)
        ij = self._cells(xy)
        ok = np.all((ij >= 1) & (ij < self.n - 1), axis=1)
        i, j = np.clip(ij[:, 0], 1, self.n - 2), np.clip(ij[:, 1], 1, self.n - 2)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                free = self.free[a, b] * np.exp(-self.decay * (t - self.free_stamp[a, b]))
                hits = self.hits[a, b] * np.exp(-self.decay * (t - self.stamp[a, b]))
                ok &= (free >= min_free) & (hits < max_hits)
        return ok

    def nearest(self, xy: np.ndarray, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(distance to the nearest static cell's surface, its centre); inf/NaN beyond two
        cells."""
        m = len(xy)
        dist = np.full(m, np.inf)
        corr = np.full((m, 2), np.nan)
        if self.origin is None or m == 0:
            return dist, corr
        ij = self._cells(xy)[:, None, :] + self._offsets[None]
        ok = np.all((ij >= 0) & (ij < self.n), axis=2)
        ijc = np.clip(ij, 0, self.n - 1)
        h = self.hits[ijc[..., 0], ijc[..., 1]] * np.exp(
            -self.decay * (t - self.stamp[ijc[..., 0], ijc[..., 1]]))
        static = ok & (h >= self.min_hits)
        centres = self.origin + (ij + 0.5) * self.resolution
        d = np.where(static, norm(xy[:, None, :] - centres, axis=2), np.inf)
        k = np.argmin(d, axis=1)
        rows = np.arange(m)
        best = d[rows, k]
        found = np.isfinite(best)
        dist[found] = np.maximum(best[found] - 0.5 * self.resolution, 0.0)
        corr[found] = centres[rows[found], k[found]]
        return dist, corr


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray]:
    """Least-squares rotation angle and translation taking ``src`` (K, 2) onto ``dst``."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - cs, dst - cd
    ang = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])),
                     float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    c, s = math.cos(ang), math.sin(ang)
    rot = np.array([[c, -s], [s, c]])
    return ang, cd - rot @ cs


def icp_static_fraction(points: np.ndarray, background: MapBackground | AccumulatedBackground,
                        tol: np.ndarray, t: float, iterations: int, max_shift_m: float,
                        max_rot_rad: float, inlier_m: float,
                        first: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """Share of a cluster's points on the background after aligning it by ICP.

    Correspondences further than ``inlier_m`` are outliers and take no part in a fit; an
    alignment that needs more than ``max_shift_m`` (of the cluster centroid) or
    ``max_rot_rad`` is not accepted, since the ego pose is never that wrong -- the share
    before that step is returned. ``first``: ``background.nearest(points, t)`` when the
    caller has it already.
    """
    cur = points
    centroid = points.mean(axis=0)
    dist, corr = background.nearest(cur, t) if first is None else first
    best = float(np.mean(dist <= tol))
    total_rot = 0.0
    for _ in range(iterations):
        inl = dist < inlier_m
        if inl.sum() < 2 or best >= 1.0:
            break
        ang, tr = rigid_fit(cur[inl], corr[inl])
        c, s = math.cos(ang), math.sin(ang)
        nxt = cur @ np.array([[c, s], [-s, c]]) + tr
        total_rot += ang
        if (abs(total_rot) > max_rot_rad
                or np.linalg.norm(nxt.mean(axis=0) - centroid) > max_shift_m):
            break
        cur = nxt
        dist, corr = background.nearest(cur, t)
        best = max(best, float(np.mean(dist <= tol)))
    return best

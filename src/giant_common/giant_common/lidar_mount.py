"""A LiDAR mounted away from the robot's centre: its pose in ``base_link`` and its scans about
the centre.

Most robots carry the scanner off-centre (a TurtleBot3's ``base_scan`` sits 3.2 cm behind the
axle). The returns themselves convert exactly: beam ``i`` at range ``r`` is the point
``mount * (r cos a_i, r sin a_i)`` in ``base_link`` (:func:`scan_points`). The policy's
observation, however, is a fixed beam layout *about the centre* (beam ``k`` at angle
``angle_min + k * increment`` from the heading), and the rays of an off-centre sensor do not
pass through the centre, so :func:`recentre_scan` re-bins; the approximation is:

* each output beam is raycast from the centre against the surface the scan describes: the
  polyline through adjacent returns, joined where they are closer than
  ``join_factor * range * increment + join_min_m`` (one surface seen by neighbouring beams;
  a larger jump is an edge, left open) -- exact for flat surfaces, a chord for curved ones;
* a return that is part of no surface (a thin object hit by one beam) counts on the output
  beam nearest its bearing, so it is never lost between two output beams; so does any return
  for an output beam that hit no surface (just past the end of one);
* an output beam with neither is a no-return (``inf``), or NaN (REP 117: erroneous) when the
  sensor beam looking the same way was NaN, so a broken sensor stays visible downstream;
* returns farther than the output ``range_max`` from the centre read as no-return; whatever
  only the centre could see (behind an object, from the sensor's viewpoint) is unknown to the
  sensor and reads as the surface behind it or as no-return.

With the mount at the centre and no yaw the scan passes through unchanged; with a yaw that is
a whole number of increments of a full-circle layout it is rolled (both exact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from giant_common.localisation import compose, inverse
from giant_common.robot import LidarParams

JOIN_FACTOR = 2.0   # adjacent returns this many beam spacings apart are still one surface
JOIN_MIN_M = 0.05   # ... or this close in metres (range noise at short range)


@dataclass(frozen=True)
class LidarMount:
    """The sensor's pose in ``base_link``: x, y (m) and yaw (rad) -- robot.yaml's
    ``lidar.mount_x``, ``lidar.mount_y``, ``lidar.mount_yaw`` (checked there)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    @classmethod
    def of(cls, lidar: LidarParams) -> LidarMount:
        return cls(float(lidar.mount_x), float(lidar.mount_y), float(lidar.mount_yaw))

    @property
    def pose(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw], dtype=float)

    @property
    def centred(self) -> bool:
        return self.x == 0.0 and self.y == 0.0 and self.yaw == 0.0


def sensor_poses(poses: np.ndarray, mount: LidarMount) -> np.ndarray:
    """World poses (..., 3) of the sensors of robots at ``poses``."""
    return compose(np.asarray(poses, dtype=float), np.broadcast_to(mount.pose, np.shape(poses)))


def valid_returns(ranges: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    """Beams with a return (REP 117): finite, >= range_min, < range_max and > 0."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(ranges) & (ranges >= range_min) & (ranges < range_max) & (ranges > 0)


def scan_points(ranges: np.ndarray, angle_min: float, angle_increment: float,
                mount: LidarMount) -> np.ndarray:
    """Every beam's return as a point (beams, 2) in ``base_link`` (exact; not-a-return beams
    give non-finite points, select them with :func:`valid_returns`)."""
    r = np.asarray(ranges, dtype=float)
    a = mount.yaw + angle_min + angle_increment * np.arange(r.shape[-1])
    with np.errstate(invalid="ignore"):
        local = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
    return local + np.array([mount.x, mount.y])


def _rolled(r: np.ndarray, mount: LidarMount, angle_min: float, inc: float, beams: int,
            out: tuple[float, float, int]) -> np.ndarray | None:
    """The exact answer when only the yaw differs by whole increments of one full circle."""
    if mount.x != 0.0 or mount.y != 0.0:
        return None
    if out[2] != beams or abs(out[0] - angle_min) > 1e-9 or abs(out[1] - inc) > 1e-12:
        return None
    if abs(beams * inc - 2.0 * math.pi) > 1e-9 * beams:
        return None if mount.yaw else r.copy()
    k = mount.yaw / inc
    if abs(k - round(k)) > 1e-9:
        return None
    return np.roll(r, int(round(k)))


def recentre_scan(ranges: np.ndarray, angle_min: float, angle_increment: float,
                  range_min: float, range_max: float, mount: LidarMount,
                  out: tuple[float, float, int], out_range_max: float | None = None
                  ) -> np.ndarray:
    """A mounted sensor's scan as seen from the robot's centre, in the layout ``out`` =
    (angle_min, angle_increment, beams) relative to the heading (module docstring).

    Returns float64 ranges: distances from the centre, ``inf`` for no return, NaN where the
    sensor reported an error in that direction.
    """
    r = np.asarray(ranges, dtype=float).reshape(-1)
    n = len(r)
    rmax_out = float(range_max if out_range_max is None else out_range_max)
    same = _rolled(r, mount, angle_min, angle_increment, n, out)
    if same is not None:
        return same
    a0, inc, beams = float(out[0]), float(out[1]), int(out[2])
    phi = a0 + inc * np.arange(beams)
    d = np.stack([np.cos(phi), np.sin(phi)], axis=-1)                       # (B, 2)
    best = np.full(beams, np.inf)
    ok = valid_returns(r, range_min, range_max)
    pts = scan_points(r, angle_min, angle_increment, mount)
    idx = np.flatnonzero(ok)
    full = n * angle_increment >= 2.0 * math.pi - 1.5 * angle_increment
    if len(idx):
        # 1. the surface: segments between adjacent returns close enough to be one surface
        nxt = (idx + 1) % n if full else idx + 1
        pair = (nxt < n) & ok[np.minimum(nxt, n - 1)]
        i0, i1 = idx[pair], nxt[pair]
        gap = np.linalg.norm(pts[i1] - pts[i0], axis=1)
        join = JOIN_FACTOR * np.maximum(r[i0], r[i1]) * angle_increment + JOIN_MIN_M
        keep = gap <= join
        a, e = pts[i0[keep]], pts[i1[keep]] - pts[i0[keep]]                # (S, 2)
        if len(a):
            den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]   # (B, S)
            safe = np.where(np.abs(den) > 1e-12, den, 1.0)
            t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / safe
            s = (a[None, :, 0] * d[:, None, 1] - a[None, :, 1] * d[:, None, 0]) / safe
            hit = (np.abs(den) > 1e-12) & (t > 0.0) & (s >= -1e-9) & (s <= 1.0 + 1e-9)
            best = np.minimum(best, np.where(hit, t, np.inf).min(axis=1))
        # 2. returns on the output beam nearest their bearing: isolated ones (a thin object
        # hit by one beam) always, the others only where the surface gave no hit
        joined = np.zeros(n, dtype=bool)
        joined[i0[keep]] = joined[i1[keep]] = True
        p = pts[idx]
        k = np.rint((np.arctan2(p[:, 1], p[:, 0]) - a0) / inc).astype(np.int64)
        dist = np.hypot(p[:, 0], p[:, 1])
        if beams * inc >= 2.0 * math.pi - 1e-9:
            k %= beams
        inside = (k >= 0) & (k < beams)
        binned = np.full(beams, np.inf)
        np.minimum.at(binned, k[inside], dist[inside])
        alone = inside & ~joined[idx]
        np.minimum.at(best, k[alone], dist[alone])
        best = np.where(np.isfinite(best), best, binned)
    best[best >= rmax_out] = np.inf
    # 3. no return where the sensor's own beam in that direction was an error -> NaN
    bad = ~np.isfinite(best) & np.isnan(r).any()
    if bad.any():
        far = np.stack([rmax_out * d[bad, 0], rmax_out * d[bad, 1], np.zeros(bad.sum())], -1)
        rel = compose(np.broadcast_to(inverse(mount.pose), far.shape), far)
        j = np.rint((np.arctan2(rel[:, 1], rel[:, 0]) - angle_min) / angle_increment)
        j = j.astype(np.int64) % n if full else j.astype(np.int64)
        inside = (j >= 0) & (j < n)
        nan = np.zeros(int(bad.sum()), dtype=bool)
        nan[inside] = np.isnan(r[j[inside]])
        rows = np.flatnonzero(bad)
        best[rows[nan]] = np.nan
    return best



def scan_about_centre(mount: LidarMount, ranges: np.ndarray, angle_min: float,
                      angle_increment: float, range_min: float, range_max: float,
                      layout: tuple[float, float, int]) -> tuple[np.ndarray, float, float]:
    """(ranges, angle_min, angle_increment) of a received scan as seen from the centre: the
    scan itself for a centred mount, else :func:`recentre_scan` into ``layout``."""
    if mount.centred:
        return ranges, angle_min, angle_increment
    out = recentre_scan(ranges, angle_min, angle_increment, range_min, range_max, mount, layout)
    return out.astype(np.float32), float(layout[0]), float(layout[1])

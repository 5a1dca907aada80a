"""Splitting a scan's returns into clusters, and per-cluster features.

A planar scan is ordered by angle, so neighbouring returns of one object are neighbouring
beams: a cluster is a run of consecutive returns whose successive points are closer than a
gap that grows with range (beam spacing and range noise both grow with it). This is O(M),
needs no parameters beyond the gap, and keeps two robots apart as long as one beam passes
between them -- something a density rule (DBSCAN) cannot guarantee at 3 degrees per beam.
The run wrapping around the end of a 360-degree scan is merged with the first one.

Features are computed for all clusters at once with ``np.*.reduceat`` over contiguous runs
(no Python loop per cluster), which keeps a scan well under a millisecond.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from giant_tracker.scan import ScanPoints
from giant_tracker.vec import clip, columns, diff1, norm, run_lengths


def segment(pts: ScanPoints, n_beams: int, full_circle: bool, gap_m: float,
            gap_range_frac: float) -> tuple[ScanPoints, np.ndarray, np.ndarray]:
    """Cluster the returns of one scan, or of several robots' scans (``pts.robot``): a
    cluster never spans two robots' returns.

    Returns the points re-ordered so that every cluster is a contiguous run (only a cluster
    wrapping around a full circle needs moving, within its robot's block), the start index
    of each run and, for each re-ordered point, its index in ``pts``.
    """
    m = len(pts)
    order = np.arange(m)
    if m == 0:
        return pts, np.zeros(0, dtype=np.int64), order
    step = norm(diff1(pts.xy), axis=1)
    limit = gap_m + gap_range_frac * np.minimum(pts.rng[:-1], pts.rng[1:])
    # A beam without a return between two returns means the beam passed between them.
    brk = (step > limit) | (diff1(pts.beam) > 1)
    rob = pts.robots()
    if pts.robot is not None:
        brk |= diff1(rob) != 0
    starts = np.concatenate([[0], brk.nonzero()[0] + 1]).astype(np.int64)
    if not full_circle or len(starts) < 2:
        return pts, starts, order
    # Per robot block [first, end): its first and last runs merge across beam 0.
    first = np.ones(len(starts), dtype=bool)
    first[1:] = rob[starts[1:]] != rob[starts[:-1]]
    block = first.cumsum() - 1
    a = starts[first]
    end = np.concatenate((a[1:], [m]))
    is_last = np.concatenate((first[1:], [True]))  # the last run of its robot's block
    last_start = starts[is_last]
    lo, hi = a, end - 1
    wrap = norm(pts.xy.take(hi, axis=0) - pts.xy.take(lo, axis=0), axis=1)
    merge = ((last_start > a) & (pts.beam[lo] == 0) & (pts.beam[hi] == n_beams - 1)
             & (wrap <= gap_m + gap_range_frac * np.minimum(pts.rng[hi], pts.rng[lo])))
    if not merge.any():
        return pts, starts, order
    shift = np.where(merge, end - last_start, 0)
    length = end - a
    a_p, s_p, n_p = a.repeat(length), shift.repeat(length), length.repeat(length)
    order = a_p + (order - a_p - s_p) % n_p
    pts = pts.take(order)
    last = is_last & ~first
    moved = merge[block]
    starts = (starts + np.where(moved & ~first, shift[block], 0))[~(moved & last)]
    return pts, starts, order


@dataclass
class Clusters:
    """Features of C clusters (contiguous runs ``starts[c]:starts[c] + count[c]`` of the points).

    centroid, centre, closest: (C, 2) world points (centre: estimated object centre; closest:
    the return nearest to the sensor); extent: (C,) bounding-box diagonal; rng: (C,) distance
    from the sensor to the centre; bearing: (C, 2) unit vector sensor -> centre;
    bearing_std: (C,) standard deviation of the centre's bearing (rad); is_disc: (C,) the
    centre comes from the disc model (else from the centroid); disc_misfit: (C,) mean squared
    normalised distance of the returns from that disc's circle (about 1 for a disc of radius
    r under the range noise, larger for walls and other shapes; 0 without the disc model).
    """

    starts: np.ndarray
    count: np.ndarray
    centroid: np.ndarray
    centre: np.ndarray
    closest: np.ndarray
    extent: np.ndarray
    rng: np.ndarray
    bearing: np.ndarray
    bearing_std: np.ndarray
    is_disc: np.ndarray
    disc_misfit: np.ndarray

    def __len__(self) -> int:
        return len(self.starts)

    def select(self, keep: np.ndarray) -> Clusters:
        """The clusters where ``keep`` is true (start indices still refer to the same points)."""
        k = keep.nonzero()[0]
        return Clusters(self.starts.take(k), self.count.take(k), self.centroid.take(k, axis=0),
                        self.centre.take(k, axis=0), self.closest.take(k, axis=0),
                        self.extent.take(k), self.rng.take(k), self.bearing.take(k, axis=0),
                        self.bearing_std.take(k), self.is_disc.take(k), self.disc_misfit.take(k))


def cluster_features(pts: ScanPoints, starts: np.ndarray, disc_radius: float,
                     ranges: np.ndarray | None = None, increment: float = 0.0,
                     full_circle: bool = False, no_return: float = np.inf,
                     sigma_frac: float = 0.0) -> Clusters:
    """Centroids, object centres, closest returns and sizes of all clusters.

    With ``disc_radius`` r > 0 the centre is that of a disc of radius r (the fleet's robots),
    found from what the beams say about its silhouette: every beam of the cluster hit the
    disc, so its bearing lies within +-asin(r/d) of each of them; a neighbouring beam that
    went past (no return, or a return further than the disc) bounds it from that side, while
    one stopped by something nearer (an occluder) says nothing. The middle of that interval
    is the bearing and its width the bearing's uncertainty -- so a robot half hidden behind
    another is not pulled towards the visible half, it is reported as uncertain across the
    beam. The range is the average of depth + sqrt(r^2 - l^2) over the returns (l: lateral
    offset from the centre line), free of the ~0.8 r bias a centroid has towards the sensor,
    a bias that turns with the bearing and would read as false velocity.

    ``ranges`` (the whole scan, for the neighbouring beams; (R, beams) for several robots'
    scans, ``pts.robot`` saying whose), ``increment`` (beam spacing),
    ``full_circle``, ``no_return`` (ranges at or beyond it are "no return") and
    ``sigma_frac`` (range noise) describe the scan. With r = 0, and for clusters wider than
    3 r, the centroid is used (no shape prior).
    """
    m = len(pts)
    if len(starts) == 0:
        z2, z1 = np.zeros((0, 2)), np.zeros(0)
        return Clusters(starts, np.zeros(0, dtype=np.int64), z2, z2, z2, z1, z1, z2, z1,
                        np.zeros(0, dtype=bool), z1)
    count = run_lengths(starts, m)
    # Each cluster's sensor position.
    origin = pts.origin if pts.origin.ndim == 1 else pts.origin.take(starts, axis=0)
    centroid = np.add.reduceat(pts.xy, starts, axis=0) / count[:, None]
    lo_xy = np.minimum.reduceat(pts.xy, starts, axis=0)
    hi_xy = np.maximum.reduceat(pts.xy, starts, axis=0)
    extent = norm(hi_xy - lo_xy, axis=1)
    label = np.arange(len(starts)).repeat(count)
    rmin = np.minimum.reduceat(pts.rng, starts)
    # The first return of each cluster at its minimum range.
    index = np.arange(m)
    closest = pts.xy.take(np.minimum.reduceat(np.where(pts.rng == rmin[label], index, m), starts),
                          axis=0)

    def centroid_bearing_std() -> np.ndarray:
        """A centroid's bearing uncertainty: the beam spacing or the cluster's angular size."""
        cdist = np.maximum(norm(centroid - origin, axis=1), 1e-9)
        return np.maximum(increment, extent / cdist) / math.sqrt(12.0)

    centre = centroid
    if disc_radius <= 0.0 or increment <= 0.0:
        bearing_std = centroid_bearing_std()
        is_disc = np.zeros(len(starts), dtype=bool)
        misfit = np.zeros(len(starts))
    else:
        r = disc_radius
        dir_first = pts.dir.take(starts, axis=0)
        th_first = np.arctan2(dir_first[:, 1], dir_first[:, 0])
        off = (index - starts[label]) * increment  # beam angle - first beam's angle
        span = (count - 1) * increment
        dc0 = np.add.reduceat(pts.rng, starts) / count + 0.785 * r
        alpha = np.arcsin(clip(r / dc0, 0.0, 1.0))
        lo, hi = span - alpha, alpha  # every hit beam lies within the silhouette
        if ranges is not None and len(ranges):
            n = ranges.shape[-1]
            # Several robots' scans: each cluster looks at its own robot's row.
            rob_c = None if ranges.ndim == 1 else pts.robots()[starts]
            b_first = pts.beam[starts]
            b_last = pts.beam[starts + count - 1]
            beyond = dc0 + (0.05 + 2.0 * sigma_frac * dc0)  # a return further than the disc
            with np.errstate(invalid="ignore"):
                for nb, side in ((b_first - 1, -1), (b_last + 1, 1)):
                    rn = ranges[nb % n] if rob_c is None else ranges[rob_c, nb % n]
                    went_past = (rn >= no_return) | (rn > beyond)
                    if not full_circle:  # the neighbouring beam must exist
                        went_past &= (b_first > 0) if side < 0 else (b_last < n - 1)
                    if side < 0:
                        lo = np.where(went_past, np.maximum(lo, alpha - increment), lo)
                    else:
                        hi = np.where(went_past, np.minimum(hi, span + increment - alpha), hi)
        bad = hi < lo  # inconsistent with a disc of radius r (noise, another shape)
        mid = np.where(bad, 0.5 * span, 0.5 * (lo + hi))
        width = np.where(bad, increment, hi - lo)
        phi = th_first + mid
        ang = off - mid[label]
        lateral = pts.rng * np.sin(ang)
        depth = pts.rng * np.cos(ang) + np.sqrt(np.maximum(r * r - lateral * lateral, 0.0))
        dc = np.add.reduceat(depth, starts) / count
        disc = origin + dc[:, None] * columns(np.cos(phi), np.sin(phi))
        # Wider clusters are not one disc (two robots side by side, a box): keep the centroid.
        is_disc = extent <= 3.0 * r
        bearing_std = np.maximum(width, 0.1 * increment) / math.sqrt(12.0)
        if is_disc.all():
            centre = disc
        else:
            centre = np.where(is_disc[:, None], disc, centroid)
            bearing_std = np.where(is_disc, bearing_std, centroid_bearing_std())
        resid = norm(pts.xy - disc.take(label, axis=0), axis=1) - r
        sig2 = (sigma_frac * pts.rng) ** 2 + 0.03 ** 2
        misfit = np.add.reduceat(resid * resid / sig2, starts) / count
    crel = centre - origin
    crng = norm(crel, axis=1)
    bearing = crel / np.maximum(crng, 1e-9)[:, None]
    return Clusters(starts, count, centroid, centre, closest, extent, crng, bearing, bearing_std,
                    is_disc, misfit)


def split_by_tracks(xy: np.ndarray, starts: np.ndarray, centres: np.ndarray, radius: float,
                    reach: float, min_width: float, robot: np.ndarray | None = None,
                    centre_robot: np.ndarray | None = None) -> np.ndarray:
    """Split clusters that cover several tracked objects (robots passing close together).

    Neighbouring robots a beam cannot separate form one run of returns; measured as one,
    they drag one track to their middle and leave the other coasting on a stale velocity.
    Only runs wider than ``min_width`` (more than one disc can explain) are considered. Each
    of their returns is given to the track whose predicted disc surface (``centres``,
    ``radius``) is nearest, if within ``reach``; the run is cut where that owner changes.
    Isolated single-return changes are smoothed away so that one noisy return does not cut
    a robot. With several robots' scans, ``robot`` (M,) and ``centre_robot`` (K,) say whose
    return and whose track each is: a return is only ever given to its own robot's tracks.
    Returns the new start indices.
    """
    m = len(xy)
    if len(centres) < 2 or m < 2:
        return starts
    ends = np.concatenate((starts[1:], [m])) - 1
    wide = norm(xy.take(ends, axis=0) - xy.take(starts, axis=0), axis=1) > min_width
    if not wide.any():
        return starts
    in_wide = wide.repeat(run_lengths(starts, m))
    owner = _nearest_surface(xy, in_wide, centres, radius, reach, robot, centre_robot)
    if m >= 3:  # a lone return between two of one owner belongs to that owner
        lone = (owner[1:-1] != owner[:-2]) & (owner[:-2] == owner[2:])
        if robot is not None:
            lone &= (robot[1:-1] == robot[:-2]) & (robot[1:-1] == robot[2:])
        owner[1:-1][lone] = owner[:-2][lone]
    # Pairs of consecutive returns inside one wide run.
    same = in_wide[:-1].copy()
    same[starts[1:] - 1] = False
    cut = same & (owner[:-1] != owner[1:]) & (owner[:-1] >= 0) & (owner[1:] >= 0)
    if not cut.any():
        return starts
    return np.union1d(starts, cut.nonzero()[0] + 1).astype(np.int64)


def _nearest_surface(xy: np.ndarray, in_wide: np.ndarray, centres: np.ndarray, radius: float,
                     reach: float, robot: np.ndarray | None, centre_robot: np.ndarray | None
                     ) -> np.ndarray:
    """Per return: the index of the centre (of its own robot) whose disc surface is nearest,
    if within ``reach``, else -1 -- computed only where it can matter, for the returns of
    wide runs and their two neighbours (the smoothing looks one return either side); -1
    elsewhere. Only a robot's own pairs are formed: with a whole fleet's returns and
    tracks, all pairs would be quadratic in the fleet size."""
    m = len(xy)
    need = in_wide.copy()
    need[1:] |= in_wide[:-1]
    need[:-1] |= in_wide[1:]
    idx = need.nonzero()[0]
    if robot is None or centre_robot is None:
        robot, centre_robot = np.zeros(m, dtype=np.int64), np.zeros(len(centres), dtype=np.int64)
    n_rob = int(max(robot.max(), centre_robot.max())) + 1
    lo = np.searchsorted(centre_robot, np.arange(n_rob))
    cnt = np.searchsorted(centre_robot, np.arange(n_rob), side="right") - lo
    rp = robot[idx]
    idx, rp = idx[cnt[rp] > 0], rp[cnt[rp] > 0]
    owner = np.full(m, -1, dtype=np.int64)
    if len(idx) == 0:
        return owner
    k = cnt[rp]
    first = k.cumsum() - k
    pos = np.arange(int(k.sum()))
    pi = idx.repeat(k)
    cj = lo[rp].repeat(k) + pos - first.repeat(k)
    d = np.abs(norm(xy.take(pi, axis=0) - centres.take(cj, axis=0), axis=1) - radius)
    best = np.minimum.reduceat(d, first)
    # The first centre at the minimum, as argmin over the robot's centres in order.
    arg = cj[np.minimum.reduceat(np.where(d == best.repeat(k), pos, len(pos)), first)]
    owner[idx] = np.where(best < reach, arg, -1)
    return owner

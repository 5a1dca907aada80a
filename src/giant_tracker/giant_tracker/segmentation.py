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

from dataclasses import dataclass

import numpy as np

from .scan import ScanPoints


def segment(pts: ScanPoints, n_beams: int, full_circle: bool, gap_m: float,
            gap_range_frac: float) -> tuple[ScanPoints, np.ndarray, np.ndarray]:
    """Cluster the returns of one scan.

    Returns the points re-ordered so that every cluster is a contiguous run (only a cluster
    wrapping around a full circle needs moving), the start index of each run and, for each
    re-ordered point, its index in ``pts``.
    """
    m = len(pts)
    order = np.arange(m)
    if m == 0:
        return pts, np.zeros(0, dtype=np.int64), order
    step = np.linalg.norm(np.diff(pts.xy, axis=0), axis=1)
    limit = gap_m + gap_range_frac * np.minimum(pts.rng[:-1], pts.rng[1:])
    # A beam without a return between two returns means the beam passed between them.
    brk = (step > limit) | (np.diff(pts.beam) > 1)
    starts = np.concatenate([[0], np.flatnonzero(brk) + 1])
    if full_circle and len(starts) > 1 and pts.beam[0] == 0 and pts.beam[-1] == n_beams - 1:
        wrap = np.linalg.norm(pts.xy[-1] - pts.xy[0])
        if wrap <= gap_m + gap_range_frac * min(pts.rng[-1], pts.rng[0]):
            shift = m - starts[-1]
            pts = ScanPoints(np.roll(pts.xy, shift, axis=0), np.roll(pts.beam, shift),
                             np.roll(pts.rng, shift), np.roll(pts.dir, shift, axis=0), pts.origin)
            starts = np.concatenate([[0], starts[1:-1] + shift])
            order = np.roll(order, shift)
    return pts, starts.astype(np.int64), order


@dataclass
class Clusters:
    """Features of C clusters (contiguous runs ``starts[c]:starts[c] + count[c]`` of the points).

    centroid, centre, closest: (C, 2) world points (centre: estimated object centre; closest:
    the return nearest to the sensor); extent: (C,) bounding-box diagonal; rng: (C,) distance
    from the sensor to the centre; bearing: (C, 2) unit vector sensor -> centre.
    """

    starts: np.ndarray
    count: np.ndarray
    centroid: np.ndarray
    centre: np.ndarray
    closest: np.ndarray
    extent: np.ndarray
    rng: np.ndarray
    bearing: np.ndarray

    def __len__(self) -> int:
        return len(self.starts)


def cluster_features(pts: ScanPoints, starts: np.ndarray, disc_radius: float) -> Clusters:
    """Centroids, object centres, closest returns and sizes of all clusters.

    With ``disc_radius`` > 0 the centre is that of a disc of this radius seen from the
    sensor: every return at lateral offset l from the sensor-centroid line lies
    sqrt(r^2 - l^2) in front of the centre, so averaging depth + sqrt(r^2 - l^2) gives a
    centre free of the bias a plain centroid has towards the sensor (about 0.8 r), a bias
    whose direction turns as the bearing changes and which would show up as false velocity.
    With 0, and for clusters wider than 3 r, the centroid is used (no shape prior).
    """
    m = len(pts)
    if len(starts) == 0:
        z2, z1 = np.zeros((0, 2)), np.zeros(0)
        return Clusters(starts, np.zeros(0, dtype=np.int64), z2, z2, z2, z1, z1, z2)
    count = np.diff(np.append(starts, m))
    centroid = np.add.reduceat(pts.xy, starts, axis=0) / count[:, None]
    lo = np.minimum.reduceat(pts.xy, starts, axis=0)
    hi = np.maximum.reduceat(pts.xy, starts, axis=0)
    extent = np.linalg.norm(hi - lo, axis=1)
    label = np.repeat(np.arange(len(starts)), count)
    rmin = np.minimum.reduceat(pts.rng, starts)
    first = np.flatnonzero(pts.rng == rmin[label])
    _, pick = np.unique(label[first], return_index=True)
    closest = pts.xy[first[pick]]

    rel = centroid - pts.origin
    dist = np.linalg.norm(rel, axis=1)
    u = rel / np.maximum(dist, 1e-9)[:, None]
    if disc_radius > 0.0:
        d = pts.xy - pts.origin
        depth = np.einsum("ij,ij->i", d, u[label])
        lateral = d[:, 0] * -u[label, 1] + d[:, 1] * u[label, 0]
        lat0 = np.add.reduceat(lateral, starts) / count
        half = np.sqrt(np.maximum(disc_radius ** 2 - (lateral - lat0[label]) ** 2, 0.0))
        cdepth = np.add.reduceat(depth + half, starts) / count
        disc = pts.origin + cdepth[:, None] * u + lat0[:, None] * np.stack([-u[:, 1], u[:, 0]], 1)
        # Wider clusters are not one disc (two robots side by side, a box): keep the centroid.
        centre = np.where((extent <= 3.0 * disc_radius)[:, None], disc, centroid)
    else:
        centre = centroid
    crel = centre - pts.origin
    crng = np.linalg.norm(crel, axis=1)
    bearing = crel / np.maximum(crng, 1e-9)[:, None]
    return Clusters(starts, count, centroid, centre, closest, extent, crng, bearing)

"""Vectorised, exact 2-D LiDAR for many robots in many worlds at once.

Instead of intersecting every beam with every object (beams x objects work), each object
near a robot is turned into the interval of beam indices it can possibly occlude -- a disc of
radius r at distance d subtends +-asin(r/d), a segment the arc between its end points -- and
only those (object, beam) pairs are intersected analytically. The work is proportional to
the number of beams that actually hit something, which is what makes 64 worlds x 16 robots
fast in numpy. Ranges are exact to floating-point rounding; beams without a return read
``range_max`` here (the ROS adapter turns them into +inf per REP 117).

Beam layout (shared with the ROS LaserScan): a full circle uses angle_min = -pi and
increment 2*pi/beams (beam ``beams//2`` points straight ahead); a partial field of view is
centred on the heading, angle_min = -fov/2, increment fov/(beams-1).
"""

from __future__ import annotations

import math

import numpy as np
from giant_common.lidar_beams import TWO_PI, beam_angles, beam_layout
from giant_common.robot import LidarParams

__all__ = ["beam_angles", "beam_layout", "scan"]


def _expand(k_lo: np.ndarray, k_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For entries with inclusive integer ranges [k_lo, k_hi]: (entry index, k) per member."""
    counts = np.maximum(k_hi - k_lo + 1, 0)
    total = int(counts.sum())
    entry = np.repeat(np.arange(len(counts)), counts)
    start = np.cumsum(counts) - counts
    k = k_lo[entry] + (np.arange(total) - start[entry])
    return entry, k


def _beam_candidates(centre: np.ndarray, half: np.ndarray, spec: LidarParams
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Beams that may fall inside angular intervals (centre +- half, relative to angle_min).

    Returns (entry index, beam index) pairs.
    """
    _, inc, full = beam_layout(spec)
    n = spec.beams
    u = np.mod(centre, TWO_PI)
    half = half + 1e-9
    if full:
        lo = np.ceil((u - half) / inc).astype(np.int64)
        hi = np.floor((u + half) / inc).astype(np.int64)
        hi = np.minimum(hi, lo + n - 1)
        entry, k = _expand(lo, hi)
        return entry, np.mod(k, n)
    entries, beams = [], []
    for shift in (-TWO_PI, 0.0, TWO_PI):
        lo = np.maximum(np.ceil((u + shift - half) / inc).astype(np.int64), 0)
        hi = np.minimum(np.floor((u + shift + half) / inc).astype(np.int64), n - 1)
        e, k = _expand(lo, hi)
        entries.append(e)
        beams.append(k)
    return np.concatenate(entries), np.concatenate(beams)


def scan(origins: np.ndarray, spec: LidarParams, *,
         discs: np.ndarray | None = None, disc_mask: np.ndarray | None = None,
         self_index: np.ndarray | None = None,
         segments: np.ndarray | None = None, seg_mask: np.ndarray | None = None,
         disc_hits: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Ranges (W, M, beams) seen from ``origins`` (W, M, 3: x, y, heading).

    discs (W, D, 3) are every round body in each world (other robots and obstacles) with an
    optional validity mask (W, D); ``self_index`` (W, M) is, for each scanning robot, the index
    of its own disc in ``discs`` (-1 for none), which it does not see. segments (W, S, 4) are
    walls, with an optional mask (W, S). A LiDAR whose origin lies inside a disc reads 0.

    ``disc_hits``: also return (W, M, D) how many of each robot's beams return from each disc
    (the nearest thing on the beam, within range): which bodies the LiDAR actually sees, and
    so what a LiDAR tracker can report, as opposed to everything within range.
    """
    origins = np.asarray(origins, dtype=float)
    W, M = origins.shape[:2]
    n = spec.beams
    rmax = spec.range_max
    a0, inc, _ = beam_layout(spec)
    out = np.full((W, M, n), rmax)
    flat_out = out.reshape(-1)
    ox, oy, oth = origins[..., 0], origins[..., 1], origins[..., 2]
    inside = np.zeros((W, M), dtype=bool)
    disc_returns = None     # (flat beam index, range, flat (world, robot, disc) index)

    if discs is not None and discs.shape[1] > 0:
        dx = discs[:, None, :, 0] - ox[:, :, None]
        dy = discs[:, None, :, 1] - oy[:, :, None]
        r = np.broadcast_to(discs[:, None, :, 2], dx.shape)
        d = np.hypot(dx, dy)
        valid = d - r < rmax
        if disc_mask is not None:
            valid &= disc_mask[:, None, :]
        if self_index is not None:
            valid &= np.arange(discs.shape[1])[None, None, :] != self_index[:, :, None]
        inside |= np.any(valid & (d <= r), axis=2)
        valid &= d > r
        wi, mi, ji = np.nonzero(valid)
        if len(wi):
            dd, rr = d[wi, mi, ji], r[wi, mi, ji]
            phi = np.arctan2(dy[wi, mi, ji], dx[wi, mi, ji])
            entry, k = _beam_candidates(phi - oth[wi, mi] - a0, np.arcsin(rr / dd), spec)
            # Beam direction relative to the bearing of the disc centre.
            delta = oth[wi[entry], mi[entry]] + a0 + inc * k - phi[entry]
            de, re = dd[entry], rr[entry]
            along = de * np.cos(delta)
            across = de * np.sin(delta)
            disc_term = re * re - across * across
            ok = (disc_term >= 0.0) & (along > 0.0)
            t = along[ok] - np.sqrt(disc_term[ok])
            idx = ((wi[entry] * M + mi[entry]) * n + k)[ok]
            np.minimum.at(flat_out, idx, np.minimum(t, rmax))
            disc_returns = (idx, t, ((wi * M + mi) * discs.shape[1] + ji)[entry][ok])

    if segments is not None and segments.shape[1] > 0:
        ax = segments[:, None, :, 0] - ox[:, :, None]
        ay = segments[:, None, :, 1] - oy[:, :, None]
        bx = segments[:, None, :, 2] - ox[:, :, None]
        by = segments[:, None, :, 3] - oy[:, :, None]
        ex, ey = bx - ax, by - ay
        ee = ex * ex + ey * ey
        tt = np.clip(-(ax * ex + ay * ey) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        dist = np.hypot(ax + tt * ex, ay + tt * ey)
        valid = dist < rmax
        if seg_mask is not None:
            valid &= seg_mask[:, None, :]
        wi, mi, si = np.nonzero(valid)
        if len(wi):
            sax, say = ax[wi, mi, si], ay[wi, mi, si]
            sex, sey = ex[wi, mi, si], ey[wi, mi, si]
            p1 = np.arctan2(say, sax)
            p2 = np.arctan2(say + sey, sax + sex)
            span = np.mod(p2 - p1 + math.pi, TWO_PI) - math.pi
            centre = p1 + 0.5 * span - oth[wi, mi] - a0
            entry, k = _beam_candidates(centre, 0.5 * np.abs(span), spec)
            ang = oth[wi[entry], mi[entry]] + a0 + inc * k
            cx, cy = np.cos(ang), np.sin(ang)
            qx, qy = sax[entry], say[entry]
            fx, fy = sex[entry], sey[entry]
            denom = cx * fy - cy * fx
            safe = np.where(np.abs(denom) > 1e-15, denom, 1.0)
            t = (qx * fy - qy * fx) / safe
            s = (qx * cy - qy * cx) / safe
            ok = (np.abs(denom) > 1e-15) & (t >= 0.0) & (s >= -1e-12) & (s <= 1.0 + 1e-12)
            idx = ((wi[entry] * M + mi[entry]) * n + k)[ok]
            np.minimum.at(flat_out, idx, np.minimum(t[ok], rmax))

    out[inside] = 0.0
    if not disc_hits:
        return out
    hits = np.zeros((W, M, 0 if discs is None else discs.shape[1]), dtype=np.int64)
    if disc_returns is not None:
        idx, t, pair = disc_returns
        # a beam returns from the disc that set its (final) range; robots inside a disc see none
        won = (t < rmax) & (t <= flat_out[idx]) & ~inside.reshape(-1)[idx // n]
        np.add.at(hits.reshape(-1), pair[won], 1)
    return out, hits

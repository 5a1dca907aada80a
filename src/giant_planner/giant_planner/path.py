"""From a cell path to the path the local policy follows: straighten, then resample.

The policy's running target is "nearest path point + H" (H = 5 in the paper's code), so the
spacing of the points *is* the look-ahead distance: the points must be evenly spaced along the
path, and the last one must be the goal itself. An 8-connected search produces 45-degree
staircases, so the path is first reduced to its turning points and, optionally, straightened by
line of sight (exact segment checks, never through a blocked cell), then resampled.
"""

from __future__ import annotations

import numpy as np

from giant_planner.inflation import InflatedGrid, segments_clear

#: at most this many later vertices are tried as a shortcut target from each vertex
SHORTCUT_WINDOW = 64
#: grid columns crossed by the line-of-sight checks batched into one call (a bound on the
#: temporary arrays; the result does not depend on it)
SHORTCUT_BLOCK = 16384


def dedupe(points: np.ndarray) -> np.ndarray:
    """Drop consecutive duplicates (zero-length segments)."""
    if len(points) < 2:
        return points
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.any(np.diff(points, axis=0) != 0.0, axis=1)
    return points[keep]


def turning_points(points: np.ndarray) -> np.ndarray:
    """Drop interior points where the direction does not change (same polyline, fewer points)."""
    points = dedupe(points)
    if len(points) < 3:
        return points
    d = np.diff(points, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = np.sum(d[:-1] * d[1:], axis=1)
    keep = np.ones(len(points), dtype=bool)
    keep[1:-1] = (cross != 0.0) | (dot <= 0.0)
    return points[keep]


def shortcut(grid: InflatedGrid, points: np.ndarray, window: int = SHORTCUT_WINDOW) -> np.ndarray:
    """Greedy line-of-sight straightening of a polyline in grid units (u, v).

    From each kept vertex, jump to the farthest of the next ``window`` vertices that can be
    reached in a straight line through free cells; when the cost gradient is on, through cells
    of base cost only, so that straightening does not undo the gradient's preference for the
    middle of passages (inside narrow passages the staircase is then kept). Consecutive input
    vertices are kept as they are when nothing better is visible, so the result never enters a
    blocked cell and is never longer than the input.

    Each segment's check is independent of the others, so the candidates of many vertices are
    checked in one :func:`segments_clear` call (its cost is mostly per call), in blocks of
    about ``SHORTCUT_BLOCK`` crossed columns so that a long polyline stays cheap.
    """
    m = len(points)
    if m < 3:
        return points
    if window < 2:
        return points[np.arange(m)]
    # candidate pairs (i, j), j = i+2 .. min(m, i+1+window)-1, grouped by i (each i >= 1 pair)
    rows = np.arange(m - 2)
    cnt = np.minimum(rows + 1 + window, m) - (rows + 2)
    first = np.cumsum(cnt) - cnt
    ii = np.repeat(rows, cnt)
    jj = np.arange(len(ii)) - np.repeat(first, cnt) + ii + 2
    # columns each pair's check crosses (at most |du| + 2), cumulated, to cut blocks
    work = np.cumsum(np.abs(points[jj, 0] - points[ii, 0]) + 2.0)
    avoid = grid.base_cost != 1
    nxt = np.arange(1, m)              # next kept vertex after each vertex, once known
    known = np.zeros(m, dtype=bool)
    out = [0]
    i = 0
    while i < m - 1:
        if i < m - 2 and not known[i]:
            p0 = int(first[i])
            budget = (work[p0 - 1] if p0 else 0.0) + SHORTCUT_BLOCK
            p1 = max(int(np.searchsorted(work, budget, side="right")), p0 + int(cnt[i]))
            i1 = int(ii[p1 - 1])       # last row of the block; trim to whole rows
            p1 = int(first[i1] + cnt[i1])
            ok = segments_clear(grid, points[ii[p0:p1]], points[jj[p0:p1]], avoid_cost=avoid)
            blk = slice(i, i1 + 1)
            far = np.maximum.reduceat(np.where(ok, jj[p0:p1], 0), first[blk] - p0)
            nxt[blk] = np.maximum(far, rows[blk] + 1)
            known[blk] = True
        i = int(nxt[i])
        out.append(i)
    return points[out]


def polyline_length(points: np.ndarray) -> float:
    """Total length of a polyline (N, 2)."""
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T))) if len(points) > 1 else 0.0


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` of arc length from the first vertex, plus the exact last vertex.

    All gaps along the path are exactly ``spacing`` except the last, which is in (0, spacing].
    A zero-length path becomes its single point.
    """
    if spacing <= 0.0:
        raise ValueError(f"path spacing must be > 0 m, got {spacing}")
    return _resample(dedupe(np.asarray(points, dtype=float)), spacing)[0]


def _resample(points: np.ndarray, spacing: float
              ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """:func:`resample` of deduplicated ``points``: (samples, arc length at each vertex, arc
    length at each sample), the last two None for a single point."""
    if len(points) < 2:
        return points[:1].copy(), None, None
    seg = np.hypot(*np.diff(points, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    n = int(np.ceil(total / spacing - 1e-9))
    targets = np.append(spacing * np.arange(n), total)
    x = np.interp(targets, s, points[:, 0])
    y = np.interp(targets, s, points[:, 1])
    out = np.column_stack([x, y])
    out[-1] = points[-1]
    return out, s, targets


def resample_clear(grid: InflatedGrid, points: np.ndarray, spacing: float) -> np.ndarray:
    """:func:`resample` in grid units, keeping the corners that a chord would cut.

    Joining evenly spaced points cuts the polyline's corners; where the chord between two
    neighbouring points is not clear of blocked cells, the polyline's vertices between them
    are kept as extra points, so the point-to-point path is as safe as the planned polyline.
    Elsewhere the spacing is exactly ``spacing`` of arc length.
    """
    if spacing <= 0.0:
        raise ValueError(f"path spacing must be > 0 m, got {spacing}")
    points = dedupe(np.asarray(points, dtype=float))
    out, s_vertex, s_sample = _resample(points, spacing)
    if len(points) < 3 or len(out) < 2:
        return out
    inner = np.arange(1, len(points) - 1)
    # chord index k for each inner vertex: s_sample[k] < s_vertex <= s_sample[k+1]
    k = np.searchsorted(s_sample, s_vertex[inner], side="left") - 1
    # a vertex within 1e-12 of a sample is that sample (finite values: isclose with rtol 0)
    off_sample = np.abs(s_vertex[inner] - s_sample[k + 1]) > 1e-12
    chord_has = np.zeros(len(out), dtype=bool)
    chord_has[k[off_sample]] = True
    chords = np.flatnonzero(chord_has)
    if chords.size == 0:
        return out
    chord_bad = np.zeros(len(out), dtype=bool)
    chord_bad[chords[~segments_clear(grid, out[chords], out[chords + 1])]] = True
    keep = inner[chord_bad[k] & off_sample]
    if keep.size == 0:
        return out
    s_all = np.concatenate([s_sample, s_vertex[keep]])
    order = np.argsort(s_all, kind="stable")
    return np.vstack([out, points[keep]])[order]

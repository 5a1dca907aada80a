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
    """
    m = len(points)
    if m < 3:
        return points
    out = [0]
    i = 0
    while i < m - 1:
        cand = np.arange(i + 2, min(m, i + 1 + window))
        j = i + 1
        if cand.size:
            ok = segments_clear(grid, points[i], points[cand], avoid_cost=grid.base_cost != 1)
            if ok.any():
                j = int(cand[ok][-1])
        out.append(j)
        i = j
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
    points = dedupe(np.asarray(points, dtype=float))
    if len(points) < 2:
        return points[:1].copy()
    seg = np.hypot(*np.diff(points, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    n = int(np.ceil(total / spacing - 1e-9))
    targets = np.append(spacing * np.arange(n), total)
    x = np.interp(targets, s, points[:, 0])
    y = np.interp(targets, s, points[:, 1])
    out = np.column_stack([x, y])
    out[-1] = points[-1]
    return out


def resample_clear(grid: InflatedGrid, points: np.ndarray, spacing: float) -> np.ndarray:
    """:func:`resample` in grid units, keeping the corners that a chord would cut.

    Joining evenly spaced points cuts the polyline's corners; where the chord between two
    neighbouring points is not clear of blocked cells, the polyline's vertices between them
    are kept as extra points, so the point-to-point path is as safe as the planned polyline.
    Elsewhere the spacing is exactly ``spacing`` of arc length.
    """
    points = dedupe(np.asarray(points, dtype=float))
    out = resample(points, spacing)
    if len(points) < 3 or len(out) < 2:
        return out
    s_vertex = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    s_sample = np.append(spacing * np.arange(len(out) - 1), s_vertex[-1])
    inner = np.arange(1, len(points) - 1)
    # chord index k for each inner vertex: s_sample[k] < s_vertex <= s_sample[k+1]
    k = np.searchsorted(s_sample, s_vertex[inner], side="left") - 1
    on_sample = np.isclose(s_vertex[inner], s_sample[k + 1], rtol=0.0, atol=1e-12)
    chords = np.unique(k[~on_sample])
    if chords.size == 0:
        return out
    bad = chords[~segments_clear(grid, out[chords], out[chords + 1])]
    if bad.size == 0:
        return out
    keep = inner[np.isin(k, bad) & ~on_sample]
    s_all = np.concatenate([s_sample, s_vertex[keep]])
    order = np.argsort(s_all, kind="stable")
    return np.vstack([out, points[keep]])[order]

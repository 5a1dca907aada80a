"""Small array helpers for the per-scan hot path.

The tracker runs once per scan per robot (40 robots x 10 Hz in an evaluation), on arrays of
a few dozen points, so the Python-level overhead of a numpy convenience function can cost
more than its arithmetic. These helpers do the same arithmetic -- bit for bit -- without it.
"""

from __future__ import annotations

import numpy as np


def norm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Euclidean norm along ``axis`` of a real float array: exactly what
    ``np.linalg.norm(x, axis=axis)`` computes (sqrt of the summed squares), minus the
    argument handling around it.

    Along a last axis of two (planar points, the usual case) the two squares are added
    directly: the same sum, without a reduction whose inner loop runs once per point."""
    if x.shape[axis] == 2 and axis in (-1, x.ndim - 1):
        a, b = x[..., 0], x[..., 1]
        return np.sqrt(a * a + b * b)
    return np.sqrt(np.add.reduce(x * x, axis=axis))


def columns(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 2) array of the columns ``a`` and ``b`` (N,): ``np.column_stack([a, b])``
    without its per-call conversions."""
    out = np.empty((len(a), 2), dtype=np.result_type(a, b))
    out[:, 0] = a
    out[:, 1] = b
    return out


def clip(x: np.ndarray | float, lo: float, hi: float) -> np.ndarray:
    """``np.clip(x, lo, hi)`` for lo <= hi (NaN stays NaN), as two ufunc calls instead of
    clip's dispatch layers."""
    return np.minimum(np.maximum(x, lo), hi)


def diff1(a: np.ndarray) -> np.ndarray:
    """First difference of a 1-D array (``np.diff(a)``), or of the rows of a 2-D one
    (``np.diff(a, axis=0)``)."""
    return a[1:] - a[:-1]


def run_lengths(starts: np.ndarray, n: int) -> np.ndarray:
    """Lengths of the runs starting at ``starts`` (ascending, non-empty) in 0..n-1:
    ``np.diff(np.append(starts, n))`` without np.append's argument handling."""
    out = np.empty_like(starts)
    out[:-1] = starts[1:] - starts[:-1]
    out[-1] = n - starts[-1]
    return out

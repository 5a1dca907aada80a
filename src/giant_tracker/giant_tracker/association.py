"""Optimal one-to-one assignment of clusters to tracks inside a Mahalanobis gate.

Greedy nearest-neighbour assignment swaps identities when two robots pass close to each
other; the globally optimal assignment (Hungarian / Jonker-Volgenant, scipy's
``linear_sum_assignment``) over gated squared Mahalanobis distances does not take one
track's best cluster at the cost of another's. Pairs outside the gate cost a prohibitive
constant and are dropped after solving, so a gated pair is never forced.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from giant_tracker.vec import columns

_FORBIDDEN = 1e9


def associate(d2: np.ndarray, dist: np.ndarray, gate_chi2: float, gate_max_m: float,
              allowed: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Assign measurements to tracks.

    d2: (T, M) squared Mahalanobis distances; dist: (T, M) Euclidean distances (m); allowed:
    optional (T, M) mask of pairs that may be matched at all. Returns (pairs (K, 2) of
    (track, measurement) indices, unmatched track indices, unmatched measurement indices).
    """
    t, m = d2.shape
    if t == 0 or m == 0:
        return (np.zeros((0, 2), dtype=np.int64), np.arange(t), np.arange(m))
    ok = (d2 <= gate_chi2) & (dist <= gate_max_m)
    if allowed is not None:
        ok &= allowed
    cost = np.where(ok, d2, _FORBIDDEN)
    rows, cols = linear_sum_assignment(cost)
    keep = ok[rows, cols]
    rows, cols = rows[keep], cols[keep]
    pairs = columns(rows.astype(np.int64), cols.astype(np.int64))
    return pairs, _others(t, rows), _others(m, cols)


def _others(n: int, taken: np.ndarray) -> np.ndarray:
    """Sorted indices in 0..n-1 not in ``taken`` (setdiff1d's result, without its sorting
    cost: this runs for every scan of every robot)."""
    free = np.ones(n, dtype=bool)
    free[taken] = False
    return free.nonzero()[0]

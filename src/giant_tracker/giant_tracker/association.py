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
    rows, cols = _solve(d2, ok)
    pairs = columns(rows.astype(np.int64), cols.astype(np.int64))
    return pairs, _others(t, rows), _others(m, cols)


def _solve(d2: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The optimal assignment over the gated pairs ``ok`` (T, M): (rows, columns) of the
    matched pairs, by row."""
    rows, cols = linear_sum_assignment(np.where(ok, d2, _FORBIDDEN))
    keep = ok[rows, cols]
    return rows[keep], cols[keep]


def associate_blocks(d2: np.ndarray, dist: np.ndarray, blk: np.ndarray, ti: np.ndarray,
                     mi: np.ndarray, gate_chi2: float, gate_max_m: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`associate` in each of several independent blocks at once (the robots of a
    fleet, each assigning its own clusters to its own tracks).

    The pairs (P,) are those of every block's tracks x measurements grid, block by block
    (``blk`` non-decreasing) and row-major inside a block, as ``block_pairs`` of
    :mod:`.batch` lists them: track ``ti``, measurement ``mi``, with their d2 and dist.
    Returns the matched (track, measurement) indices, sorted by track.

    Mostly no track has two measurements in its gate and no measurement two tracks: the
    gated pairs are then disjoint, and the optimal assignment is exactly those pairs
    (leaving one out would leave a gated pair unmatched or force a prohibitive one). Only a
    block where gates overlap is solved.
    """
    gated = (d2 <= gate_chi2) & (dist <= gate_max_m)
    ok = gated.nonzero()[0]
    gt, gm = ti[ok], mi[ok]
    if len(ok) == 0:
        return gt, gm
    shared = (np.bincount(gt)[gt] > 1) | (np.bincount(gm)[gm] > 1)
    if not shared.any():
        return gt, gm
    hard = np.zeros(int(blk[-1]) + 1, dtype=bool)
    hard[blk[ok[shared]]] = True
    easy = ~hard[blk[ok]]
    got_t, got_m = [gt[easy]], [gm[easy]]
    hard = hard.nonzero()[0]
    lo, hi = np.searchsorted(blk, hard), np.searchsorted(blk, hard, side="right")
    for a, b in zip(lo.tolist(), hi.tolist(), strict=True):
        t0, m0 = int(ti[a]), int(mi[a])
        shape = (int(ti[b - 1]) - t0 + 1, int(mi[b - 1]) - m0 + 1)
        rows, cols = _solve(d2[a:b].reshape(shape), gated[a:b].reshape(shape))
        got_t.append(rows + t0)
        got_m.append(cols + m0)
    gt, gm = np.concatenate(got_t), np.concatenate(got_m)
    order = np.argsort(gt, kind="stable")
    return gt[order], gm[order]


def _others(n: int, taken: np.ndarray) -> np.ndarray:
    """Sorted indices in 0..n-1 not in ``taken`` (setdiff1d's result, without its sorting
    cost: this runs for every scan of every robot)."""
    free = np.ones(n, dtype=bool)
    free[taken] = False
    return free.nonzero()[0]

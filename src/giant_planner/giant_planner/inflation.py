"""Inflate obstacles by the robot radius plus a margin, and the optional cost gradient.

After inflation the robot is a point: a cell is *blocked* when its centre is closer than
``inflation_radius`` (robot radius + safety margin) to an obstacle cell, so a path through free
cells keeps the body at least the margin away from every obstacle. The distance comes from one
Euclidean distance transform (scipy, C), computed once per map and cached with the result.

Distances are measured from cell centre to the *edge* of the nearest obstacle cell, taken as
the centre-to-centre distance minus half a cell. That is exact for walls along the grid axes and
overestimates the clearance to a diagonal corner by at most (sqrt(2) - 1)/2 = 0.21 cell (1 cm at
0.05 m); the simulator's rasteriser marks every cell a wall touches, which is conservative by
more than that.

The outside of the map is treated like unknown cells: with ``outside_is_obstacle`` (the default
unknown policy) the grid is padded with obstacles before the transform, so plans also keep clear
of the map's edge, where nothing is known.

The optional gradient makes free cells near the inflated zone more expensive, so that shortest
paths prefer the middle of passages: a cell at clearance ``c`` beyond the inflation radius costs
``1 + weight * max(0, 1 - c / scaling_distance)``, quantised to 1/16 because the compiled search
works on integer costs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from giant_planner.grid import GridSpec

#: cost units per unit cost when the gradient is on (integer search: 1/16 resolution)
GRADIENT_BASE = 16


@dataclass(frozen=True)
class InflatedGrid:
    """The planning grid of one map: what is blocked, what each free cell costs to enter."""

    spec: GridSpec
    obstacles: np.ndarray        # (H, W) bool: obstacle cells before inflation
    clearance: np.ndarray        # (H, W) float, m: centre to nearest obstacle edge (inf if none)
    blocked: np.ndarray          # (H, W) bool: obstacle or closer than inflation_radius
    cost: np.ndarray             # (H, W) int16: 0 blocked, else base_cost .. base_cost*(1+w)
    base_cost: int               # cost of a free cell away from obstacles (1, or 16 with gradient)
    inflation_radius: float      # m
    column_prefix: np.ndarray    # (H+1, W) int32: blocked cells below each row, per column
    costly_prefix: np.ndarray    # (H+1, W) int32: the same for blocked or above-base-cost cells

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape

    def blocked_reason(self, row: int, col: int) -> str:
        """Why cell (row, col) cannot be entered, for error messages."""
        if self.obstacles[row, col]:
            return "is an obstacle (or unknown, treated as an obstacle)"
        return (f"is inside the inflated zone: clearance {self.clearance[row, col]:.3f} m < "
                f"inflation radius {self.inflation_radius:.3f} m")


def inflate(spec: GridSpec, obstacles: np.ndarray, inflation_radius: float, *,
            outside_is_obstacle: bool = True, cost_scaling_distance: float = 0.0,
            cost_weight: float = 0.0) -> InflatedGrid:
    """Inflate ``obstacles`` (H, W) bool of a grid ``spec``; see the module docstring."""
    obstacles = np.asarray(obstacles, dtype=bool)
    if obstacles.shape != spec.shape:
        raise ValueError(f"obstacle mask has shape {obstacles.shape}, grid is {spec.shape}")
    if inflation_radius < 0 or cost_scaling_distance < 0 or cost_weight < 0:
        raise ValueError("inflation_radius, cost_scaling_distance and cost_weight must be >= 0")
    res = spec.resolution
    reach = inflation_radius + cost_scaling_distance
    pad = int(math.ceil(reach / res)) + 2 if outside_is_obstacle else 0
    padded = np.pad(obstacles, pad, constant_values=True) if pad else obstacles
    if padded.any():
        centre_dist = distance_transform_edt(~padded)
        if pad:
            centre_dist = centre_dist[pad:-pad, pad:-pad]
        clearance = np.where(obstacles, 0.0, (centre_dist - 0.5) * res)
    else:
        clearance = np.full(spec.shape, np.inf)
    blocked = obstacles | (clearance < inflation_radius)

    if cost_scaling_distance > 0.0 and cost_weight > 0.0:
        base = GRADIENT_BASE
        beyond = np.maximum(clearance - inflation_radius, 0.0)
        decay = np.clip(1.0 - beyond / cost_scaling_distance, 0.0, 1.0)
        cost = np.rint(base * (1.0 + cost_weight * decay))
    else:
        base = 1
        cost = np.ones(spec.shape)
    cost = np.where(blocked, 0, cost).astype(np.int16)

    prefix = column_prefix(blocked)
    costly = column_prefix(blocked | (cost > base)) if base != 1 else prefix
    return InflatedGrid(spec, obstacles, clearance, blocked, cost, base, inflation_radius, prefix,
                        costly)


def column_prefix(mask: np.ndarray) -> np.ndarray:
    """(H+1, W): number of True cells in rows < r of each column (row 0 = 0)."""
    prefix = np.zeros((mask.shape[0] + 1, mask.shape[1]), dtype=np.int32)
    np.cumsum(mask, axis=0, out=prefix[1:])
    return prefix


def segments_clear(grid: InflatedGrid, a: np.ndarray, b: np.ndarray,
                   avoid_cost: bool = False) -> np.ndarray:
    """Whether each straight segment ``a[i] -> b[i]`` (grid units, (u, v)) avoids blocked cells.

    With ``avoid_cost`` the segment must also avoid cells whose gradient cost is above the base
    cost (so that straightening keeps the gradient's preference for the middle of passages).

    Exact, not sampled: for every grid column a segment crosses, the range of rows it spans in
    that column is computed and checked with the per-column prefix sums of blocked cells (one
    vectorised pass for all segments). Cells are closed squares: one touched only at an edge or
    a corner counts as crossed, which is conservative and matches the search's "no corner
    cutting" rule (a diagonal step past a blocked corner cell is not clear). Segments touching
    the outside of the grid are not clear.
    """
    b = np.asarray(b, dtype=float)
    m = len(b)
    if m == 0:
        return np.zeros(0, dtype=bool)
    a = np.asarray(a, dtype=float)
    H, W = grid.shape
    bu, bv = b[:, 0], b[:, 1]
    au, av = a[..., 0], a[..., 1]   # one point (2,) or one per segment (m, 2)
    swap = bu < au
    ul = np.where(swap, bu, au)
    vl = np.where(swap, bv, av)
    ur = np.where(swap, au, bu)
    vr = np.where(swap, av, bv)
    # closed cells: a coordinate exactly on a grid line touches the cells on both sides
    c_lo = (np.ceil(ul) - 1).astype(np.int64)
    n = np.floor(ur).astype(np.int64) - c_lo + 1
    du = ur - ul
    vertical = du == 0.0
    slope = np.where(vertical, 0.0, (vr - vl) / np.where(vertical, 1.0, du))
    # one row per (segment, crossed column), segments contiguous; the per-segment values are
    # repeated in one call (this function runs for every shortcut and resample of every plan)
    start = np.cumsum(n) - n
    su, sr, sv, sk, svr = np.repeat(np.column_stack([ul, ur, vl, slope, vr]), n, axis=0).T
    col = np.arange(len(su)) + np.repeat(c_lo - start, n)
    ua = np.maximum(su, col)
    ub = np.minimum(sr, col + 1)
    va = sv + (ua - su) * sk
    vb = sv + (ub - su) * sk
    if vertical.any():
        vb = np.where(np.repeat(vertical, n), svr, vb)
    r_lo = (np.ceil(np.minimum(va, vb)) - 1).astype(np.int64)
    r_hi = np.floor(np.maximum(va, vb)).astype(np.int64)

    outside = (col < 0) | (col >= W) | (r_lo < 0) | (r_hi >= H)
    # flat indices into the (H+1, W) prefix sums, clamped (outside rows are bad anyway);
    # r_lo <= r_hi, so inside the grid the count below is >= 0
    prefix = (grid.costly_prefix if avoid_cost else grid.column_prefix).ravel()
    colc = np.minimum(np.maximum(col, 0), W - 1)
    hi = (np.minimum(np.maximum(r_hi, -1), H - 1) + 1) * W + colc
    lo = np.minimum(np.maximum(r_lo, 0), H) * W + colc
    bad = outside | (prefix[hi] != prefix[lo])
    return ~np.logical_or.reduceat(bad, start)

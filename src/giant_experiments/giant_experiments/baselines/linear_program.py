"""ORCA's 2-D linear program, a line-by-line port of RVO2 2.0.3 ``Agent.cc``.

Why our own copy: RVO2 (through ``pyrvo``) computes the ORCA half-planes for us -- the
static-obstacle ones are the intricate part -- but its solver only knows a maximum-speed
circle. The non-holonomic extension needs one more convex constraint, the polygon of
holonomic velocities a differential-drive robot can track within its error bound
(``nonholonomic.py``). So we read RVO2's half-planes and solve the program here with the
polygon's edges added as hard constraints in front of the obstacle lines.

A line is (point, direction) with the feasible half-plane on its LEFT, as in RVO2. Lines
before ``n_hard`` are hard (kinematics, static obstacles); the rest (other robots) may be
violated by the smallest possible amount when the program is infeasible (``linear_program3``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

EPSILON = 1e-5   # RVO_EPSILON

# The programs are sequential and small (tens of lines), so they run on plain Python floats:
# indexing numpy arrays element by element would cost more than the arithmetic. The loops
# keep RVO2's arithmetic operation for operation (explicit comparisons instead of min / max /
# abs calls only save the calls), so the results are the same to the last bit.
Vec = tuple[float, float]


def linear_program1(points: Sequence[Vec], dirs: Sequence[Vec], line_no: int, radius: float,
                    opt: Vec, direction_opt: bool) -> Vec | None:
    """Optimum on line ``line_no`` subject to the lines before it and the speed circle, or
    None when they leave nothing of it."""
    px, py = points[line_no]
    dx, dy = dirs[line_no]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < 0.0:
        return None
    s = math.sqrt(disc)
    t_left, t_right = -dot - s, -dot + s
    eps = EPSILON
    for (qx, qy), (ex, ey) in zip(points[:line_no], dirs[:line_no], strict=True):
        denom = dx * ey - dy * ex                       # det(d, d_i)
        numer = ex * (py - qy) - ey * (px - qx)         # det(d_i, p - p_i)
        if -eps <= denom <= eps:                        # |denom| <= EPSILON
            if numer < 0.0:
                return None
            continue
        t = numer / denom
        if denom >= 0.0:
            if t < t_right:
                t_right = t
        elif t > t_left:
            t_left = t
        if t_left > t_right:
            return None
    if direction_opt:
        t = t_right if opt[0] * dx + opt[1] * dy > 0.0 else t_left
    else:
        t = dx * (opt[0] - px) + dy * (opt[1] - py)     # clamped to [t_left, t_right]
        if t_left > t:
            t = t_left
        if t_right < t:
            t = t_right
    return (px + t * dx, py + t * dy)


def linear_program2(points: Sequence[Vec], dirs: Sequence[Vec], radius: float, opt: Vec,
                    direction_opt: bool = False) -> tuple[Vec, int]:
    """Velocity closest to ``opt`` within the circle and all lines; returns (result, index of
    the first line that could not be satisfied, or len(lines) on success)."""
    ox, oy = opt
    if direction_opt:
        rx, ry = ox * radius, oy * radius
    elif ox * ox + oy * oy > radius * radius:
        n = math.hypot(ox, oy)
        rx, ry = ox / n * radius, oy / n * radius
    else:
        rx, ry = ox, oy
    for i, ((px, py), (dx, dy)) in enumerate(zip(points, dirs, strict=True)):
        if dx * (py - ry) - dy * (px - rx) > 0.0:
            new = linear_program1(points, dirs, i, radius, opt, direction_opt)
            if new is None:
                return (rx, ry), i
            rx, ry = new
    return (rx, ry), len(points)


def linear_program3(points: Sequence[Vec], dirs: Sequence[Vec], n_hard: int, begin: int,
                    radius: float, result: Vec) -> Vec:
    """Keep the hard lines, minimise the largest violation of the soft ones from ``begin``."""
    distance = 0.0
    rx, ry = result
    eps = EPSILON
    for i in range(begin, len(points)):
        px, py = points[i]
        dx, dy = dirs[i]
        if dx * (py - ry) - dy * (px - rx) <= distance:
            continue
        proj_p, proj_d = list(points[:n_hard]), list(dirs[:n_hard])
        for (qx, qy), (ex, ey) in zip(points[n_hard:i], dirs[n_hard:i], strict=True):
            det = dx * ey - dy * ex
            if -eps <= det <= eps:                      # |det| <= EPSILON
                if dx * ex + dy * ey > 0.0:
                    continue
                proj_p.append((0.5 * (px + qx), 0.5 * (py + qy)))
            else:
                t = (ex * (py - qy) - ey * (px - qx)) / det
                proj_p.append((px + t * dx, py + t * dy))
            wx, wy = ex - dx, ey - dy
            norm = math.hypot(wx, wy)
            proj_d.append((wx / norm, wy / norm) if norm > 0 else (wx, wy))
        new, fail = linear_program2(proj_p, proj_d, radius, (-dy, dx), True)
        if fail >= len(proj_p):
            rx, ry = new
        # else: floating-point trouble; RVO2 keeps the previous result as well
        distance = dx * (py - ry) - dy * (px - rx)
    return (rx, ry)


def _as_list(a: np.ndarray | list[Vec]) -> list[Vec]:
    if isinstance(a, list):
        return a
    return np.asarray(a, dtype=float).reshape(-1, 2).tolist()   # [x, y] lists unpack alike


def solve(points: np.ndarray | list[Vec], dirs: np.ndarray | list[Vec], n_hard: int,
          radius: float, pref: Sequence[float]) -> tuple[Vec, bool]:
    """ORCA's velocity: closest to ``pref`` within all lines, else least-violating (RVO2's
    ``computeNewVelocity`` tail: linearProgram2, then linearProgram3 on failure). Lines are
    (K, 2) arrays or lists of (x, y) pairs of floats. Returns (velocity (vx, vy), whether the
    program was feasible)."""
    pts, drs = _as_list(points), _as_list(dirs)
    result, fail = linear_program2(pts, drs, radius, (float(pref[0]), float(pref[1])))
    if fail < len(pts):
        result = linear_program3(pts, drs, n_hard, fail, radius, result)
    return result, fail >= len(pts)

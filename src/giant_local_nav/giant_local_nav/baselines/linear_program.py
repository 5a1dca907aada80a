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

import numpy as np

EPSILON = 1e-5   # RVO_EPSILON


def _det(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def linear_program1(points: np.ndarray, dirs: np.ndarray, line_no: int, radius: float,
                    opt: np.ndarray, direction_opt: bool) -> np.ndarray | None:
    """Optimum on line ``line_no`` subject to the lines before it and the speed circle, or
    None when they leave nothing of it."""
    p, d = points[line_no], dirs[line_no]
    dot = float(p @ d)
    disc = dot * dot + radius * radius - float(p @ p)
    if disc < 0.0:
        return None
    s = math.sqrt(disc)
    t_left, t_right = -dot - s, -dot + s
    for i in range(line_no):
        denom = _det(d, dirs[i])
        numer = _det(dirs[i], p - points[i])
        if abs(denom) <= EPSILON:
            if numer < 0.0:
                return None
            continue
        t = numer / denom
        if denom >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return None
    if direction_opt:
        return p + (t_right if float(opt @ d) > 0.0 else t_left) * d
    t = float(d @ (opt - p))
    return p + min(max(t, t_left), t_right) * d


def linear_program2(points: np.ndarray, dirs: np.ndarray, radius: float, opt: np.ndarray,
                    direction_opt: bool = False) -> tuple[np.ndarray, int]:
    """Velocity closest to ``opt`` within the circle and all lines; returns (result, index of
    the first line that could not be satisfied, or len(lines) on success)."""
    if direction_opt:
        result = opt * radius
    elif float(opt @ opt) > radius * radius:
        result = opt / np.linalg.norm(opt) * radius
    else:
        result = opt.copy()
    for i in range(len(points)):
        if _det(dirs[i], points[i] - result) > 0.0:
            new = linear_program1(points, dirs, i, radius, opt, direction_opt)
            if new is None:
                return result, i
            result = new
    return result, len(points)


def linear_program3(points: np.ndarray, dirs: np.ndarray, n_hard: int, begin: int,
                    radius: float, result: np.ndarray) -> np.ndarray:
    """Keep the hard lines, minimise the largest violation of the soft ones from ``begin``."""
    distance = 0.0
    for i in range(begin, len(points)):
        if _det(dirs[i], points[i] - result) <= distance:
            continue
        proj_p = [points[k] for k in range(n_hard)]
        proj_d = [dirs[k] for k in range(n_hard)]
        for j in range(n_hard, i):
            det = _det(dirs[i], dirs[j])
            if abs(det) <= EPSILON:
                if float(dirs[i] @ dirs[j]) > 0.0:
                    continue
                point = 0.5 * (points[i] + points[j])
            else:
                point = points[i] + (_det(dirs[j], points[i] - points[j]) / det) * dirs[i]
            direction = dirs[j] - dirs[i]
            norm = np.linalg.norm(direction)
            proj_p.append(point)
            proj_d.append(direction / norm if norm > 0 else direction)
        pp = np.asarray(proj_p).reshape(-1, 2)
        pd = np.asarray(proj_d).reshape(-1, 2)
        new, fail = linear_program2(pp, pd, radius, np.array([-dirs[i][1], dirs[i][0]]), True)
        if fail >= len(pp):
            result = new
        # else: floating-point trouble; RVO2 keeps the previous result as well
        distance = _det(dirs[i], points[i] - result)
    return result


def solve(points: np.ndarray, dirs: np.ndarray, n_hard: int, radius: float,
          pref: np.ndarray) -> np.ndarray:
    """ORCA's velocity: closest to ``pref`` within all lines, else least-violating (RVO2's
    ``computeNewVelocity`` tail: linearProgram2, then linearProgram3 on failure)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    dirs = np.asarray(dirs, dtype=float).reshape(-1, 2)
    result, fail = linear_program2(points, dirs, radius, np.asarray(pref, dtype=float))
    if fail < len(points):
        result = linear_program3(points, dirs, n_hard, fail, radius, result)
    return result

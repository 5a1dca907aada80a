"""The non-holonomic extension of ORCA for a differential-drive robot (Alonso-Mora et al. 2010).

Idea: ORCA plans a holonomic velocity u_H; the robot tracks it with a constant (v, w) arc
that turns it onto u_H's direction within the tracking time T, then drives straight. If the
gap between the ideal holonomic path and the real one stays below E, then ORCA run with the
radius enlarged by E keeps the real robots apart.

For u_H of speed V at angle theta from the heading, turning at w = theta / T' (T' = T, or
longer when |theta| / T would exceed w_max) and driving at the v that minimises the gap,

    v* = V * (theta / 2) * cot(theta / 2)   (= V for theta = 0; 0 for |theta| = pi),

the chord of the arc points at theta / 2, so the largest gap, reached at T', is

    error(V, theta) = V * T' * |sin(theta / 2)|.

The allowed holonomic velocities (error <= E and V <= v_max) thus form the polar region
V <= V_max(theta) = min(v_max, E / (T' |sin(theta / 2)|)): a full-speed cone around the
heading that narrows to a small disc behind. It is convex (polar r(theta) ~ 1/theta for small
angles is a straight line, the rest bends inwards), so its sampled boundary polygon is used
as hard linear constraints in ORCA's linear program.
"""

from __future__ import annotations

import math

import numpy as np


def tracking_time(theta: np.ndarray, T: float, w_max: float) -> np.ndarray:
    """T' = max(T, |theta| / w_max): time to turn onto the holonomic direction."""
    return np.maximum(T, np.abs(theta) / w_max)


def tracking_error(speed: np.ndarray, theta: np.ndarray, T: float, w_max: float) -> np.ndarray:
    """Largest gap between holonomic and tracked paths: V T' |sin(theta / 2)|."""
    return np.asarray(speed) * tracking_time(theta, T, w_max) * np.abs(np.sin(np.asarray(theta)
                                                                             / 2.0))


def max_speed(theta: np.ndarray, T: float, w_max: float, v_max: float,
              error: float) -> np.ndarray:
    """V_max(theta): the fastest holonomic speed at ``theta`` tracked within ``error``."""
    s = tracking_time(theta, T, w_max) * np.abs(np.sin(np.asarray(theta, dtype=float) / 2.0))
    with np.errstate(divide="ignore"):
        return np.minimum(v_max, np.where(s > 0, error / np.where(s > 0, s, 1.0), np.inf))


def allowed_polygon(T: float, w_max: float, v_max: float, error: float,
                    samples: int) -> np.ndarray:
    """(K, 2) CCW vertices of the allowed holonomic velocities, robot frame (x = heading)."""
    theta = -np.pi + 2.0 * np.pi * np.arange(samples) / samples
    r = max_speed(theta, T, w_max, v_max, error)
    pts = r[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    return convex_hull(pts)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """CCW convex hull (monotone chain); removes the sampling's slight non-convexities."""
    p = sorted(map(tuple, np.asarray(points, dtype=float)))

    def half(seq: list) -> list:
        out: list = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(p), half(p[::-1])
    return np.asarray(lower[:-1] + upper[:-1])


def polygon_line_lists(vertices: np.ndarray, heading: float
                       ) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """The polygon (robot frame) rotated to the world heading, as the (points, directions)
    of RVO2 lines whose left side is inside, lists of (x, y) floats for the linear program.
    The rotation stays a numpy matrix product (its rounding is the reference); the edge
    directions are the same IEEE operations as numpy's, on floats."""
    c, s = np.cos(heading), np.sin(heading)
    v = (np.asarray(vertices) @ np.array([[c, s], [-s, c]])).tolist()
    dirs = []
    for (x0, y0), (x1, y1) in zip(v, v[1:] + v[:1], strict=True):
        dx, dy = x1 - x0, y1 - y0
        norm = math.sqrt(dx * dx + dy * dy)
        dirs.append((dx / norm, dy / norm))
    return v, dirs


def polygon_lines(vertices: np.ndarray, heading: float) -> tuple[np.ndarray, np.ndarray]:
    """``polygon_line_lists`` as (K, 2) arrays of points and unit directions."""
    points, dirs = polygon_line_lists(vertices, heading)
    return np.array(points, dtype=float).reshape(-1, 2), np.array(dirs, dtype=float).reshape(-1, 2)


def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one float, to the bit (NaN stays NaN, a bound equal to ``x`` keeps ``x``'s
    sign of zero) without a ufunc call."""
    x = lo if x < lo else x
    return hi if x > hi else x


def holonomic_to_unicycle(u: np.ndarray | tuple[float, float], heading: float, T: float,
                          w_max: float, v_max: float) -> tuple[float, float]:
    """(v, w) that tracks the world-frame holonomic velocity ``u`` from ``heading``.

    On floats; the transcendental functions stay numpy's (their results may differ from
    ``math``'s in the last bit on some CPUs)."""
    ux, uy = float(u[0]), float(u[1])
    speed = float(np.hypot(ux, uy))
    if speed <= 1e-9:
        return 0.0, 0.0
    z = np.exp(1j * (np.arctan2(uy, ux) - heading))
    theta = float(np.arctan2(z.imag, z.real))            # np.angle(z)
    t = abs(theta) / w_max
    t = T if t < T else t                                 # tracking_time: np.maximum(T, t)
    w = theta / t
    half = 0.5 * theta
    v = speed if abs(half) < 1e-6 else float(speed * half / np.tan(half))
    return _clip(v, 0.0, v_max), _clip(w, -w_max, w_max)

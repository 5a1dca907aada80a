"""The scenario's static geometry in the forms the two baselines understand.

``giant_common.geometry.StaticGeometry`` keeps walls as zero-thickness segments (filled
polygons contribute their edges) and round obstacles as discs. RVO2 wants closed polygons
in counter-clockwise order, so a wall becomes a thin rectangle and a disc a circumscribed
regular polygon (it contains the disc, so avoiding the polygon avoids the disc).
GA3C-CADRL only knows other agents, so -- as the GIANT paper did -- walls become chains of
small static discs and round obstacles stay discs.
"""

from __future__ import annotations

import numpy as np
from giant_common.geometry import StaticGeometry


def segment_polygons(segments: np.ndarray, half_thickness: float) -> list[np.ndarray]:
    """Each segment (S, 4) as a CCW rectangle (4, 2) around it, ``half_thickness`` on every
    side (ends included, so walls meeting at a corner overlap instead of leaving a gap)."""
    out = []
    for x1, y1, x2, y2 in np.asarray(segments, dtype=float).reshape(-1, 4):
        a, b = np.array([x1, y1]), np.array([x2, y2])
        length = np.linalg.norm(b - a)
        d = (b - a) / length if length > 1e-9 else np.array([1.0, 0.0])
        n = np.array([-d[1], d[0]])
        a, b = a - d * half_thickness, b + d * half_thickness
        h = half_thickness
        out.append(np.array([a - n * h, b - n * h, b + n * h, a + n * h]))
    return out


def disc_polygons(discs: np.ndarray, sides: int) -> list[np.ndarray]:
    """Each disc (D, 3) as a CCW regular polygon with ``sides`` vertices that contains it."""
    if sides < 3:
        raise ValueError(f"disc polygons need >= 3 sides, got {sides}")
    ang = 2.0 * np.pi * np.arange(sides) / sides
    unit = np.column_stack([np.cos(ang), np.sin(ang)]) / np.cos(np.pi / sides)
    return [np.array([x, y]) + r * unit for x, y, r in np.asarray(discs, float).reshape(-1, 3)]


def obstacle_polygons(geometry: StaticGeometry, half_thickness: float,
                      disc_sides: int) -> list[np.ndarray]:
    """Every static obstacle of ``geometry`` as a CCW polygon for RVO2."""
    return (segment_polygons(geometry.segments, half_thickness)
            + disc_polygons(geometry.discs, disc_sides))


def wall_discs(geometry: StaticGeometry, radius: float, spacing: float) -> np.ndarray:
    """(K, 3) x, y, r static discs: chains along every wall segment (centres at most
    ``spacing`` apart, both ends included) plus the geometry's own round obstacles."""
    if radius <= 0 or spacing <= 0:
        raise ValueError(f"wall disc radius and spacing must be > 0, got {radius}, {spacing}")
    chains = []
    for x1, y1, x2, y2 in geometry.segments:
        k = max(1, int(np.ceil(np.hypot(x2 - x1, y2 - y1) / spacing)))
        t = np.linspace(0.0, 1.0, k + 1)
        chains.append(np.column_stack([x1 + t * (x2 - x1), y1 + t * (y2 - y1),
                                       np.full(k + 1, radius)]))
    chains.append(np.asarray(geometry.discs, float).reshape(-1, 3))
    return np.vstack(chains) if chains else np.zeros((0, 3))

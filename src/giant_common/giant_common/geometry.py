"""Static world geometry shared by the physics, the LiDAR, the rasteriser and the renderer.

Everything static is reduced to two primitive kinds so that LiDAR ranges are exact and the
batched trainer can use the very same arrays: zero-thickness line segments (walls and the
edges of filled polygons) and discs (round obstacles). Polygons are kept as well, only so
that rasterising and rendering can fill them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class StaticGeometry:
    """The static part of a world.

    segments: (S, 4) x1, y1, x2, y2 in metres. discs: (D, 3) x, y, radius.
    polygons: filled polygons (each (K, 2)); their edges are also in ``segments``.
    bounds: (xmin, ymin, xmax, ymax) of the world, used for maps and pictures.
    """

    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    discs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    polygons: list[np.ndarray] = field(default_factory=list)
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 10.0, 10.0)

    def __post_init__(self) -> None:
        self.segments = np.asarray(self.segments, dtype=float).reshape(-1, 4)
        self.discs = np.asarray(self.discs, dtype=float).reshape(-1, 3)
        self.polygons = [np.asarray(p, dtype=float).reshape(-1, 2) for p in self.polygons]
        if np.any(self.discs[:, 2] <= 0):
            raise ValueError("disc radii must be > 0")

    def add_polygon(self, vertices: np.ndarray) -> None:
        """Add a filled polygon: kept for filling, its closed boundary added as segments."""
        v = np.asarray(vertices, dtype=float).reshape(-1, 2)
        self.polygons.append(v)
        self.segments = np.vstack([self.segments, polygon_edges(v)])

    def add_segments(self, segs: np.ndarray) -> None:
        """Add zero-thickness walls (S, 4)."""
        self.segments = np.vstack([self.segments, np.asarray(segs, dtype=float).reshape(-1, 4)])

    def add_walls(self, segs: np.ndarray, thickness: float) -> None:
        """Add walls (S, 4) of ``thickness`` metres: each is the filled rectangle around its
        centre line (``wall_rectangles``), its outline the contact and LiDAR surface; 0 adds
        them as zero-thickness segments."""
        if thickness < 0 or not np.isfinite(thickness):
            raise ValueError(f"wall thickness must be a finite value >= 0, got {thickness!r}")
        if thickness == 0:
            self.add_segments(segs)
            return
        for rect in wall_rectangles(segs, thickness):
            self.add_polygon(rect)

    def add_discs(self, discs: np.ndarray) -> None:
        """Add round obstacles (D, 3)."""
        self.discs = np.vstack([self.discs, np.asarray(discs, dtype=float).reshape(-1, 3)])

    def scaled(self, s: float) -> StaticGeometry:
        """A copy with every coordinate multiplied by ``s`` (radii of discs too)."""
        b = self.bounds
        return StaticGeometry(self.segments * s, self.discs * s, [p * s for p in self.polygons],
                              (b[0] * s, b[1] * s, b[2] * s, b[3] * s))


def polygon_edges(vertices: np.ndarray) -> np.ndarray:
    """Closed boundary of a polygon as (K, 4) segments."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    return np.hstack([v, np.roll(v, -1, axis=0)])


def wall_rectangles(segments: np.ndarray, thickness: float) -> list[np.ndarray]:
    """Each centre line (S, 4) as the CCW rectangle (4, 2) ``thickness`` wide around it.

    Why walls have a thickness: a zero-thickness wall seen end-on has no width, so no LiDAR
    beam returns from its end; a robot standing in a doorway sees nothing of the jambs
    beside it, and one heading at a free-standing wall's end sees nothing ahead. A real wall
    shows its end face. The rectangle does not reach past the line's ends, so a door keeps
    the width between its two walls' ends.
    """
    out = []
    for x1, y1, x2, y2 in np.asarray(segments, dtype=float).reshape(-1, 4):
        a, b = np.array([x1, y1]), np.array([x2, y2])
        length = float(np.hypot(*(b - a)))
        if length <= 1e-12:
            raise ValueError(f"a wall needs two distinct ends, got ({x1}, {y1}) twice")
        n = np.array([-(b - a)[1], (b - a)[0]]) / length * (thickness / 2.0)
        out.append(np.array([a - n, b - n, b + n, a + n]))
    return out


def box_walls(xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
    """The four walls of an axis-aligned rectangle, as segments."""
    return polygon_edges(np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]]))


def point_segment_distance(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance from each point (..., 2) to each segment (S, 4): shape (..., S)."""
    p = np.asarray(p, dtype=float)
    a = segs[:, :2]
    ab = segs[:, 2:] - a
    ap = p[..., None, :] - a
    denom = np.einsum("sk,sk->s", ab, ab)
    t = np.einsum("...sk,sk->...s", ap, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p[..., None, :] - closest, axis=-1)


def clearance(points: np.ndarray, geom: StaticGeometry) -> np.ndarray:
    """Distance from each point (N, 2) to the nearest static surface (inf if none)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    d = np.full(len(pts), np.inf)
    if len(geom.segments):
        d = np.minimum(d, point_segment_distance(pts, geom.segments).min(axis=1))
    if len(geom.discs):
        dd = np.linalg.norm(pts[:, None, :] - geom.discs[None, :, :2], axis=-1) - geom.discs[:, 2]
        d = np.minimum(d, dd.min(axis=1))
    inside = np.zeros(len(pts), dtype=bool)
    for poly in geom.polygons:
        inside |= points_in_polygon(pts, poly)
    d[inside] = -1.0
    return d


def points_in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule point-in-polygon for many points (N, 2) against one polygon (K, 2)."""
    x, y = points[:, 0:1], points[:, 1:2]
    x1, y1 = poly[:, 0], poly[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    cond = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    return np.logical_and(cond, x < xint).sum(axis=1) % 2 == 1

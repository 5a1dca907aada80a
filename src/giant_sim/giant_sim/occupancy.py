"""Static world <-> occupancy grid (the ROS nav_msgs/OccupancyGrid layout, without ROS).

``occupancy_grid`` rasterises the exact geometry for the planner and the map topic; cells
touched by a wall or a disc are occupied, so the grid is conservative. ``grid_to_geometry``
goes the other way for maps loaded from disk: the boundary between occupied and free cells
becomes merged wall segments, so LiDAR and contacts are exact against the cell squares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from giant_common.geometry import StaticGeometry, points_in_polygon

FREE, OCCUPIED, UNKNOWN = 0, 100, -1


@dataclass
class GridMap:
    """An occupancy grid: data (H, W) int8 with 0 free / 100 occupied / -1 unknown.

    Row 0 is the bottom of the map (y = origin[1]) and column 0 the left (x = origin[0]),
    exactly as nav_msgs/OccupancyGrid stores ``data`` row-major.
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(…, 2) world points -> (…, 2) integer (row, col) cells (may lie outside)."""
        xy = np.asarray(xy, dtype=float)
        col = np.floor((xy[..., 0] - self.origin[0]) / self.resolution).astype(int)
        row = np.floor((xy[..., 1] - self.origin[1]) / self.resolution).astype(int)
        return np.stack([row, col], axis=-1)


def occupancy_grid(geom: StaticGeometry, resolution: float = 0.05, margin: float = 0.0) -> GridMap:
    """Rasterise ``geom`` over its bounds (plus ``margin`` metres) at ``resolution``."""
    if not resolution > 0:
        raise ValueError(f"resolution must be > 0 m, got {resolution}")
    xmin, ymin, xmax, ymax = geom.bounds
    xmin, ymin, xmax, ymax = xmin - margin, ymin - margin, xmax + margin, ymax + margin
    W = int(math.ceil((xmax - xmin) / resolution - 1e-9))
    H = int(math.ceil((ymax - ymin) / resolution - 1e-9))
    occ = np.zeros((H, W), dtype=bool)
    gm = GridMap(np.zeros((H, W), dtype=np.int8), resolution, (xmin, ymin))

    def mark(cells: np.ndarray) -> None:
        # A wall lying exactly on the max bound falls on cell index H or W: keep it in the
        # last row/column (those points are inside the closed bounds).
        r, c = np.minimum(cells[:, 0], H - 1), np.minimum(cells[:, 1], W - 1)
        ok = (r >= 0) & (c >= 0) & (cells[:, 0] <= H) & (cells[:, 1] <= W)
        occ[r[ok], c[ok]] = True

    for x1, y1, x2, y2 in geom.segments:
        n = max(2, int(math.ceil(math.hypot(x2 - x1, y2 - y1) / (0.25 * resolution))) + 1)
        t = np.linspace(0.0, 1.0, n)
        mark(gm.world_to_cell(np.column_stack([x1 + t * (x2 - x1), y1 + t * (y2 - y1)])))
    for x, y, r in geom.discs:
        (r0, c0), (r1, c1) = gm.world_to_cell(np.array([[x - r, y - r], [x + r, y + r]]))
        rows, cols = np.mgrid[max(r0, 0):min(r1, H - 1) + 1, max(c0, 0):min(c1, W - 1) + 1]
        cx0 = xmin + cols * resolution
        cy0 = ymin + rows * resolution
        # Distance from the disc centre to each cell square: occupied if the disc touches it.
        dx = np.maximum(np.maximum(cx0 - x, x - (cx0 + resolution)), 0.0)
        dy = np.maximum(np.maximum(cy0 - y, y - (cy0 + resolution)), 0.0)
        hit = dx * dx + dy * dy < r * r
        occ[rows[hit], cols[hit]] = True
    for poly in geom.polygons:
        rows, cols = np.mgrid[0:H, 0:W]
        centres = np.column_stack([xmin + (cols.ravel() + 0.5) * resolution,
                                   ymin + (rows.ravel() + 0.5) * resolution])
        occ |= points_in_polygon(centres, poly).reshape(H, W)
    gm.data[occ] = OCCUPIED
    return gm


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [start, end) of True in a 1-D boolean array."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0], strict=True))


def grid_to_geometry(gm: GridMap, unknown_is_obstacle: bool = True) -> StaticGeometry:
    """Walls along every occupied/free cell boundary of a grid, merged into long segments."""
    occ = gm.data == OCCUPIED
    if unknown_is_obstacle:
        occ |= gm.data == UNKNOWN
    H, W = occ.shape
    res = gm.resolution
    ox, oy = gm.origin
    pad = np.zeros((H + 2, W + 2), dtype=bool)
    pad[1:-1, 1:-1] = occ
    segs: list[tuple[float, float, float, float]] = []
    horiz = pad[1:, 1:-1] != pad[:-1, 1:-1]  # (H+1, W): boundary below row r
    for r in np.nonzero(horiz.any(axis=1))[0]:
        y = oy + r * res
        segs += [(ox + a * res, y, ox + b * res, y) for a, b in _runs(horiz[r])]
    vert = pad[1:-1, 1:] != pad[1:-1, :-1]  # (H, W+1): boundary left of column c
    for c in np.nonzero(vert.any(axis=0))[0]:
        x = ox + c * res
        segs += [(x, oy + a * res, x, oy + b * res) for a, b in _runs(vert[:, c])]
    return StaticGeometry(segments=np.array(segs).reshape(-1, 4),
                          bounds=(ox, oy, ox + W * res, oy + H * res))


def free_space_labels(gm: GridMap, clearance: float) -> np.ndarray:
    """Connected components (8-connected) of cells at least ``clearance`` from obstacles.

    0 marks cells too close to an obstacle; used to prove every goal is reachable.
    """
    from scipy import ndimage

    free = gm.data == FREE
    dist = ndimage.distance_transform_edt(free) * gm.resolution
    ok = dist > clearance
    labels, _ = ndimage.label(ok, structure=np.ones((3, 3), dtype=int))
    return labels

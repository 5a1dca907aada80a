"""Static world <-> occupancy grid (the ROS nav_msgs/OccupancyGrid layout, without ROS).

``occupancy_grid`` rasterises the exact geometry for the planner and the map topic; cells
touched by a wall or a disc are occupied, so the grid is conservative. ``grid_to_geometry``
goes the other way for maps loaded from disk: a ``MapGeometry`` whose segments are the
boundary between obstacle and free cells, merged into long walls (so LiDAR and contacts are
exact against the cell squares, and cost what the outline costs, not what the area costs),
and which keeps the obstacle cells themselves: an obstacle region is filled, a point deep
inside one is inside, however far from its outline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from giant_common.geometry import StaticGeometry, points_in_polygon

FREE, OCCUPIED, UNKNOWN = 0, 100, -1
UNKNOWN_POLICIES = ("obstacle", "free")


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
        # Only the cells of the polygon's bounding box can have their centre inside it (the
        # even-odd count of a point outside the box is even), so only those are tested.
        (r0, c0), (r1, c1) = gm.world_to_cell(np.array([poly.min(axis=0), poly.max(axis=0)]))
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, H - 1), min(c1, W - 1)
        if r0 > r1 or c0 > c1:
            continue
        rows, cols = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        centres = np.column_stack([xmin + (cols.ravel() + 0.5) * resolution,
                                   ymin + (rows.ravel() + 0.5) * resolution])
        occ[r0:r1 + 1, c0:c1 + 1] |= points_in_polygon(centres, poly).reshape(rows.shape)
    gm.data[occ] = OCCUPIED
    return gm


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [start, end) of True in a 1-D boolean array."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0], strict=True))


def obstacle_cells(gm: GridMap, unknown: str = "obstacle") -> np.ndarray:
    """(H, W) bool: the cells a robot's body may not overlap in the simulated world.

    Occupied (100) cells always; unknown (-1) cells too unless ``unknown`` is ``"free"``.
    The values 1..99 of a ``scale``/``raw`` map are free space, as nav2's static costmap
    layer reads them by default (only 100 is lethal).
    """
    if unknown not in UNKNOWN_POLICIES:
        raise ValueError(f"unknown = {unknown!r}: accepted values are {list(UNKNOWN_POLICIES)}")
    blocked = gm.data >= OCCUPIED
    if unknown == "obstacle":
        blocked |= gm.data == UNKNOWN
    return blocked


@dataclass
class MapGeometry(StaticGeometry):
    """The static world of a loaded map: outline segments plus the filled obstacle cells.

    ``grid`` is the map as loaded (with its unknown cells: what ``/map`` publishes),
    ``blocked`` the (H, W) obstacle cells of ``grid`` under the scenario's ``unknown`` policy.
    Everything outside the map is an obstacle too: its edge is a wall.
    """

    grid: GridMap | None = None
    blocked: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    unknown: str = "obstacle"

    def cell_kinds(self, points: np.ndarray) -> list[str]:
        """'free', 'occupied', 'unknown' or 'outside' (the map) for each point (N, 2).

        A cell counts as 'free' when it is not an obstacle cell: with ``unknown: free`` an
        unknown cell is 'free' here.
        """
        rc = self.grid.world_to_cell(np.asarray(points, dtype=float).reshape(-1, 2))
        H, W = self.blocked.shape
        out = []
        for r, c in rc:
            if not (0 <= r < H and 0 <= c < W):
                out.append("outside")
            elif not self.blocked[r, c]:
                out.append("free")
            else:
                out.append("occupied" if self.grid.data[r, c] >= OCCUPIED else "unknown")
        return out

    def inside_obstacle(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: points in an obstacle cell or outside the map."""
        rc = self.grid.world_to_cell(np.asarray(points, dtype=float).reshape(-1, 2))
        H, W = self.blocked.shape
        ok = (rc[:, 0] >= 0) & (rc[:, 0] < H) & (rc[:, 1] >= 0) & (rc[:, 1] < W)
        out = np.ones(len(rc), dtype=bool)
        out[ok] = self.blocked[rc[ok, 0], rc[ok, 1]]
        return out


def grid_to_geometry(gm: GridMap, unknown: str = "obstacle") -> MapGeometry:
    """A map's obstacle cells (see ``obstacle_cells``) as a filled ``MapGeometry``.

    The segments are every boundary between an obstacle cell (or the outside of the map) and
    a free cell, merged into maximal straight runs.
    """
    blocked = obstacle_cells(gm, unknown)
    H, W = blocked.shape
    res = gm.resolution
    ox, oy = gm.origin
    pad = np.ones((H + 2, W + 2), dtype=bool)          # the outside of the map is an obstacle
    pad[1:-1, 1:-1] = blocked
    segs: list[tuple[float, float, float, float]] = []
    horiz = pad[1:, 1:-1] != pad[:-1, 1:-1]  # (H+1, W): boundary below row r
    for r in np.nonzero(horiz.any(axis=1))[0]:
        y = oy + r * res
        segs += [(ox + a * res, y, ox + b * res, y) for a, b in _runs(horiz[r])]
    vert = pad[1:-1, 1:] != pad[1:-1, :-1]  # (H, W+1): boundary left of column c
    for c in np.nonzero(vert.any(axis=0))[0]:
        x = ox + c * res
        segs += [(x, oy + a * res, x, oy + b * res) for a, b in _runs(vert[:, c])]
    return MapGeometry(segments=np.array(segs).reshape(-1, 4),
                       bounds=(ox, oy, ox + W * res, oy + H * res),
                       grid=gm, blocked=blocked, unknown=unknown)


def world_grid(geom: StaticGeometry, resolution: float) -> GridMap:
    """The occupancy grid of a static world, as ``/map`` carries it.

    A loaded map is its own grid, unknown cells included, exactly as map_server would publish
    it; any other world is rasterised at ``resolution``.
    """
    if isinstance(geom, MapGeometry) and geom.grid is not None:
        return geom.grid
    return occupancy_grid(geom, resolution)


def free_space_labels(gm: GridMap, clearance: float, free: np.ndarray | None = None,
                      diagonal: bool = True) -> np.ndarray:
    """Connected components (8-connected; 4-connected without ``diagonal``) of cells at
    least ``clearance`` from obstacles.

    ``free`` (H, W) bool says which cells are free (default: the cells of value 0); the
    outside of the grid counts as an obstacle only when ``free`` is given (a loaded map's
    edge is a wall; a rasterised world's grid ends beyond its walls). 0 marks cells too close
    to an obstacle; used to prove every goal is reachable.
    """
    from scipy import ndimage

    if free is None:
        dist = ndimage.distance_transform_edt(gm.data == FREE)
    else:
        dist = ndimage.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1]
    dist = dist * gm.resolution
    ok = dist > clearance
    structure = np.ones((3, 3), dtype=int) if diagonal else None   # None: the 4-cross
    labels, _ = ndimage.label(ok, structure=structure)
    return labels

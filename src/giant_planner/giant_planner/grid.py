"""nav_msgs/OccupancyGrid contents as numpy, and which cells count as obstacles.

The layout is ROS's: ``data`` is row-major, row 0 at the bottom (y = origin y), column 0 at the
left (x = origin x); cell (row, col) covers ``[x0 + col*res, x0 + (col+1)*res)`` in x. Inside
the planner, points are often carried in *grid units* ``(u, v) = ((x - x0)/res, (y - y0)/res)``
so that cell (r, c) is the unit square ``[c, c+1] x [r, r+1]`` and its centre ``(c+.5, r+.5)``
is exact in floating point; that keeps the line-of-sight checks exact.

Only maps whose origin has no rotation are accepted (the node rejects others): every map
published in this project, and the maps of map_server, are axis-aligned.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from giant_planner.errors import MapError

UNKNOWN = -1


@dataclass(frozen=True)
class GridSpec:
    """Size, resolution and origin of a grid (the geometry of ``OccupancyGrid.info``)."""

    width: int
    height: int
    resolution: float
    origin_x: float
    origin_y: float

    def __post_init__(self) -> None:
        if not (isinstance(self.width, int) and isinstance(self.height, int)):
            raise MapError(f"info.width/height must be integers, got {self.width!r}, "
                           f"{self.height!r}")
        if self.width < 1 or self.height < 1:
            raise MapError(f"info.width and info.height must be >= 1, got {self.width} x "
                           f"{self.height}")
        if not (math.isfinite(self.resolution) and self.resolution > 0.0):
            raise MapError(f"info.resolution must be a finite number > 0 (m/cell), got "
                           f"{self.resolution!r}")
        if not (math.isfinite(self.origin_x) and math.isfinite(self.origin_y)):
            raise MapError(f"info.origin.position must be finite, got ({self.origin_x!r}, "
                           f"{self.origin_y!r})")

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) = (height, width)."""
        return self.height, self.width

    def to_grid(self, xy: np.ndarray) -> np.ndarray:
        """World points (..., 2) -> continuous grid units (..., 2) as (u = col, v = row)."""
        xy = np.asarray(xy, dtype=float)
        return np.stack([(xy[..., 0] - self.origin_x) / self.resolution,
                         (xy[..., 1] - self.origin_y) / self.resolution], axis=-1)

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        """Grid units (..., 2) as (u, v) -> world points (..., 2)."""
        uv = np.asarray(uv, dtype=float)
        return np.stack([self.origin_x + uv[..., 0] * self.resolution,
                         self.origin_y + uv[..., 1] * self.resolution], axis=-1)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The (row, col) holding world point (x, y); may lie outside the grid."""
        u, v = self.to_grid(np.array([x, y]))
        return int(math.floor(v)), int(math.floor(u))

    def contains(self, row: int, col: int) -> bool:
        """Whether cell (row, col) is part of the grid."""
        return 0 <= row < self.height and 0 <= col < self.width

    def cell_centres(self, cells: np.ndarray) -> np.ndarray:
        """(N, 2) (row, col) cells -> (N, 2) world centres."""
        cells = np.asarray(cells)
        return self.to_world(np.stack([cells[:, 1] + 0.5, cells[:, 0] + 0.5], axis=-1))


@dataclass(frozen=True)
class OccupancyMap:
    """An occupancy grid: ``data`` (height, width) int8, -1 unknown, 0 free ... 100 occupied."""

    spec: GridSpec
    data: np.ndarray

    def __post_init__(self) -> None:
        if self.data.shape != self.spec.shape:
            raise MapError(f"data has shape {self.data.shape}, info says (height, width) = "
                           f"{self.spec.shape}")

    @classmethod
    def from_flat(cls, data: Sequence[int] | np.ndarray, width: int, height: int,
                  resolution: float, origin_x: float, origin_y: float,
                  max_cells: int = 0) -> OccupancyMap:
        """Build from the fields of a nav_msgs/OccupancyGrid (``data`` row-major).

        ``max_cells`` > 0 refuses larger maps before any work is done: preparing one costs
        about 1 s and 0.35 GB per 4 million cells, and a node busy for minutes with a map
        nobody meant to send serves no robot meanwhile.
        """
        spec = GridSpec(int(width), int(height), float(resolution), float(origin_x),
                        float(origin_y))
        if max_cells > 0 and width * height > max_cells:
            raise MapError(f"info.width x info.height = {width} x {height} = {width * height} "
                           f"cells: more than grid.max_cells = {max_cells} (raise it if this "
                           "machine has the memory and time for such a map)")
        flat = np.asarray(data)
        if flat.ndim != 1 or flat.size != width * height:
            raise MapError(f"data has {flat.size} cells, info.width * info.height = "
                           f"{width} * {height} = {width * height}")
        flat = flat.astype(np.int16, copy=False)
        bad = np.flatnonzero((flat < UNKNOWN) | (flat > 100))
        if bad.size:
            i = int(bad[0])
            raise MapError(f"data[{i}] = {int(flat[i])} (and {bad.size - 1} more): cell values "
                           "must be -1 (unknown) or 0..100 (occupancy probability in %)")
        return cls(spec, flat.astype(np.int8).reshape(height, width))


def obstacle_mask(data: np.ndarray, occupied_threshold: int, free_threshold: int,
                  unknown: str) -> np.ndarray:
    """Boolean (H, W): cells the robot must not enter, before inflation.

    ``>= occupied_threshold`` is an obstacle; ``0..free_threshold`` is free; everything else
    (-1 and the values between the thresholds, as map_server would mark "unknown") follows the
    ``unknown`` policy: ``"obstacle"`` (the safe default: an unseen area may hold a wall) or
    ``"free"`` (explore optimistically).
    """
    if unknown not in ("obstacle", "free"):
        raise ValueError(f"unknown policy {unknown!r}: accepted values are 'obstacle', 'free'")
    data = np.asarray(data)
    occupied = data >= occupied_threshold
    if unknown == "free":
        return occupied
    known_free = (data >= 0) & (data <= free_threshold)
    return ~known_free

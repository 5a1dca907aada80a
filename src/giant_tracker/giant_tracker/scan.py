"""A planar LiDAR scan as plain arrays, its validation, and its returns in the world frame.

Real sensors differ from the simulated one (beam count, field of view, range, NaNs), so
nothing here assumes the 120-beam layout: the scan carries its own geometry. Per-beam
problems (NaN, +-inf, negative, below range_min, at or beyond range_max) only drop that
beam, following REP 117; a scan whose geometry is inconsistent is rejected as a whole with a
:class:`ScanError` that names the field and the accepted values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from giant_tracker.vec import columns

TWO_PI = 2.0 * math.pi


class ScanError(ValueError):
    """A scan that cannot be interpreted; the message names the offending field."""


@dataclass(frozen=True)
class Scan:
    """One validated scan: beam i points at ``angle_min + i * angle_increment`` (robot frame,
    counter-clockwise) and reads ``ranges[i]`` metres.

    ``ranges`` may also be (R, beams): the scans of R robots' LiDARs of one geometry (a
    fleet's trackers stepped together, :mod:`.batch`), row k being robot k's scan.
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float

    @property
    def angles(self) -> np.ndarray:
        """Beam angles relative to the robot heading, (beams,)."""
        return self.angle_min + self.angle_increment * np.arange(self.ranges.shape[-1])

    @property
    def full_circle(self) -> bool:
        """True when the last beam is adjacent to the first (a 360-degree scanner)."""
        return self.ranges.shape[-1] * self.angle_increment >= TWO_PI - 1.5 * self.angle_increment


def make_scan(ranges: np.ndarray | list[float], angle_min: float, angle_increment: float,
              range_min: float, range_max: float, angle_max: float | None = None) -> Scan:
    """Validate the fields of a LaserScan-like message and return a :class:`Scan`.

    ``angle_max`` (optional, as in sensor_msgs/LaserScan) must agree with the beam count:
    ``angle_min + (len(ranges) - 1) * angle_increment`` to within half an increment.
    """
    try:
        r = np.asarray(ranges, dtype=float)
    except (TypeError, ValueError) as e:
        raise ScanError(f"ranges: must be a sequence of numbers ({e})") from e
    if r.ndim != 1:
        raise ScanError(f"ranges: must be one-dimensional, got shape {r.shape}")
    for name, v in (("angle_min", angle_min), ("angle_increment", angle_increment),
                    ("range_min", range_min), ("range_max", range_max)):
        if not isinstance(v, int | float) or not math.isfinite(v):
            raise ScanError(f"{name}: must be a finite number, got {v!r}")
    if angle_increment <= 0.0:
        raise ScanError(f"angle_increment: must be > 0 (counter-clockwise beams), got "
                        f"{angle_increment}")
    if len(r) * angle_increment > TWO_PI + 0.5 * angle_increment:
        raise ScanError(f"angle_increment: {len(r)} beams x {angle_increment} rad exceed a full "
                        "circle; accepted: beams * angle_increment <= 2*pi")
    if range_min < 0.0:
        raise ScanError(f"range_min: must be >= 0, got {range_min}")
    if range_max <= range_min:
        raise ScanError(f"range_max: must be > range_min ({range_min}), got {range_max}")
    if angle_max is not None and len(r) > 0:
        if not isinstance(angle_max, int | float) or not math.isfinite(angle_max):
            raise ScanError(f"angle_max: must be a finite number, got {angle_max!r}")
        expected = angle_min + (len(r) - 1) * angle_increment
        if abs(angle_max - expected) > 0.5 * angle_increment + 1e-6:
            raise ScanError(f"ranges: {len(r)} beams do not match angle_min..angle_max "
                            f"({angle_min:.4f}..{angle_max:.4f} rad, increment "
                            f"{angle_increment:.5f} rad => "
                            f"{round((angle_max - angle_min) / angle_increment) + 1} beams)")
    return Scan(r, float(angle_min), float(angle_increment), float(range_min), float(range_max))


@dataclass(frozen=True)
class ScanPoints:
    """The valid returns of one scan, in beam order, or of several robots' scans one after
    the other.

    xy: (M, 2) world coordinates; beam: (M,) beam indices; rng: (M,) ranges; dir: (M, 2)
    unit beam directions in the world frame; origin: (2,) sensor position in the world, or
    (M, 2) each point's sensor position; robot: None (one scan) or (M,) the row of each
    point's scan, non-decreasing (robot k's returns form one contiguous block).
    """

    xy: np.ndarray
    beam: np.ndarray
    rng: np.ndarray
    dir: np.ndarray
    origin: np.ndarray
    robot: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.rng)

    def take(self, idx: np.ndarray) -> ScanPoints:
        """The points ``idx`` (an index or mask array), in that order."""
        if idx.dtype == bool:
            idx = idx.nonzero()[0]
        origin = self.origin if self.origin.ndim == 1 else self.origin.take(idx, axis=0)
        robot = None if self.robot is None else self.robot.take(idx)
        return ScanPoints(self.xy.take(idx, axis=0), self.beam.take(idx), self.rng.take(idx),
                          self.dir.take(idx, axis=0), origin, robot)

    def robots(self) -> np.ndarray:
        """(M,) each point's scan row (zeros for a single scan)."""
        return np.zeros(len(self), dtype=np.int64) if self.robot is None else self.robot


def valid_returns(scan: Scan, max_range_m: float = 0.0, no_return_margin_m: float = 0.0
                  ) -> np.ndarray:
    """Boolean mask of the beams that carry a usable return.

    A return must be finite, >= range_min and below ``range_max - no_return_margin_m``
    (simulators report "no return" as exactly range_max), and below ``max_range_m`` if > 0.
    """
    r = scan.ranges
    limit = scan.range_max - no_return_margin_m
    if max_range_m > 0.0:
        limit = min(limit, max_range_m)
    with np.errstate(invalid="ignore"):
        return np.isfinite(r) & (r >= scan.range_min) & (r < limit) & (r > 0.0)


def scan_to_world(scan: Scan, pose: np.ndarray, max_range_m: float = 0.0,
                  no_return_margin_m: float = 0.0) -> ScanPoints:
    """The valid returns of ``scan`` taken at ``pose`` (x, y, heading) as world points.

    With (R, beams) ranges and (R, 3) poses, the returns of all R scans, robot by robot,
    each point carrying its robot's row and sensor position.
    """
    keep = valid_returns(scan, max_range_m, no_return_margin_m)
    if keep.ndim == 1:
        beam = keep.nonzero()[0]
        rng = scan.ranges[beam]
        ang = pose[2] + scan.angle_min + scan.angle_increment * beam
        origin, robot = np.asarray(pose[:2], dtype=float), None
    else:
        robot, beam = keep.nonzero()
        rng = scan.ranges[keep]  # row by row, as nonzero lists them
        pose = np.asarray(pose, dtype=float)
        ang = pose[:, 2].take(robot) + scan.angle_min + scan.angle_increment * beam
        origin = pose[:, :2].take(robot, axis=0)
    d = columns(np.cos(ang), np.sin(ang))
    return ScanPoints(origin + rng[:, None] * d, beam, rng, d, origin, robot)

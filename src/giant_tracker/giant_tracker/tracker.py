"""The detection-and-tracking pipeline of one robot: scan + odometry in, dynamic tracks out.

The pipeline itself is :mod:`giant_tracker.batch` (the steps are listed there): this is its
one-robot case, the interface of the ROS node, and the only case that may run without a map
(static returns then accumulated over time, :class:`AccumulatedBackground`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from giant_common.lidar_mount import LidarMount

from giant_tracker.background import AccumulatedBackground, MapBackground
from giant_tracker.batch import StepResult, TrackerBatch, TrackOutput
from giant_tracker.ego import EgoFilter
from giant_tracker.params import TrackerParams
from giant_tracker.scan import Scan

__all__ = ["StepResult", "Track", "TrackOutput", "Tracker"]


@dataclass
class Track:
    """The state of one track (tentative until confirmed): a snapshot of its row of the
    tracker's :class:`~giant_tracker.batch.TrackTable`."""

    id: int
    xm: np.ndarray      # (modes, 5) per-mode states of the IMM
    Pm: np.ndarray      # (modes, 5, 5)
    mu: np.ndarray      # (modes,) mode probabilities
    x: np.ndarray       # (5,) combined state x, y, vx, vy, omega
    P: np.ndarray       # (5, 5)
    first_t: float
    last_t: float
    first_pos: np.ndarray
    hits: int = 1
    confirmed: bool = False
    born_t: float = math.nan
    max_disp: float = 0.0
    closest_offset: np.ndarray = field(default_factory=lambda: np.zeros(2))
    is_disc: bool = False   # last seen as a disc of robot.radius (else: any shape)
    free_hits: int = 0      # scans in which it stood where beams used to pass (no map)
    misfit_sum: float = 0.0  # sum over updates of the cluster's disc misfit


class Tracker:
    """Detection and tracking of dynamic clusters for one robot (no ROS, no simulator)."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.batch = TrackerBatch(1, params)
        self.p = self.batch.p
        self.ego = EgoFilter(self.p.ego, self.p.sensor, self.batch.ego, 0)

    # -- configuration -------------------------------------------------------------------
    def set_map(self, data: np.ndarray | MapBackground, resolution: float = 0.0,
                origin: tuple[float, float] = (0.0, 0.0)) -> None:
        """Use a static occupancy grid as background (ROS layout, row 0 at origin y).

        A prepared :class:`MapBackground` may be passed instead, so that the trackers of
        many robots share one distance transform of the same map.
        """
        if not isinstance(data, MapBackground):
            data = MapBackground(data, resolution, origin, self.p.background.occupied_threshold)
        self.batch.set_map(data)

    def clear_map(self) -> None:
        """Fall back to accumulating static returns."""
        self.batch.clear_map()

    def reset(self) -> None:
        """Forget tracks, ego pose and accumulated background (ids keep increasing)."""
        self.batch.reset()

    @property
    def uses_map(self) -> bool:
        return self.batch.map is not None

    @property
    def map(self) -> MapBackground | None:
        return self.batch.map

    @property
    def accum(self) -> AccumulatedBackground:
        return self.batch.accum

    @property
    def mount(self) -> LidarMount:
        """The LiDAR's pose in base_link (giant_common.lidar_mount)."""
        return self.batch.mount

    @mount.setter
    def mount(self, mount: LidarMount) -> None:
        self.batch.mount = mount

    @property
    def t(self) -> float | None:
        t = float(self.batch.t[0])
        return None if math.isnan(t) else t

    @property
    def next_id(self) -> int:
        return int(self.batch.next_id[0])

    @property
    def tracks(self) -> list[Track]:
        """The current tracks, oldest first (snapshots: changing them changes nothing)."""
        tb = self.batch.tracks
        return [Track(int(tb.id[k]), tb.xm[k].copy(), tb.Pm[k].copy(), tb.mu[k].copy(),
                      tb.x[k].copy(), tb.P[k].copy(), float(tb.first_t[k]),
                      float(tb.last_t[k]), tb.first_pos[k].copy(), int(tb.hits[k]),
                      bool(tb.confirmed[k]), float(tb.born_t[k]), float(tb.max_disp[k]),
                      tb.closest_offset[k].copy(), bool(tb.is_disc[k]), int(tb.free_hits[k]),
                      float(tb.misfit_sum[k])) for k in range(len(tb))]

    # -- the pipeline --------------------------------------------------------------------
    def step(self, t: float, scan: Scan, pose: np.ndarray, twist: np.ndarray | None = None
             ) -> StepResult:
        """Process one scan taken at time ``t`` (s) from odometry ``pose`` (x, y, heading in
        the odometry frame) with odometry ``twist`` (v, w in the base frame) if known."""
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,) or not all(map(math.isfinite, pose.tolist())):
            raise ValueError(f"pose: must be 3 finite numbers (x, y, heading), got {pose}")
        twists = None
        if twist is not None:
            twist = np.asarray(twist, dtype=float)
            if twist.shape == (2,) and all(map(math.isfinite, twist.tolist())):
                twists = twist[None]
        rows = replace(scan, ranges=np.asarray(scan.ranges, dtype=float)[None])
        return self.batch.step(t, rows, pose[None], twists).result(0)

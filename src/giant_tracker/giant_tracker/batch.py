"""The detection-and-tracking pipeline, for one robot or for N robots stepped together.

Per scan of each robot:

1. ego pose: odometry pose fused with its twist (:mod:`.ego`); a jump clears everything;
2. returns -> world points (:mod:`.scan`);
3. static background (:mod:`.background`): with a map, returns within a range-dependent
   tolerance of it are removed; without one, returns on the accumulated static background;
4. clustering (:mod:`.segmentation`): runs of neighbouring returns, cut where they cover
   several tracked robots; with a map, a cluster near it is aligned to it by ICP and
   dropped if it then sits on it (coarse level); without one, a cluster partly on the
   accumulated background is background; clusters wider than ``max_extent_m`` are
   structure, never objects; a cluster's centre and its uncertainty come from the disc
   model of the fleet's robots (occlusion-aware) or the centroid;
5. tracks -- a two-mode IMM (:mod:`.imm`) of coordinated-turn Kalman filters
   (:mod:`.kalman`) -- are predicted and assigned clusters optimally inside a Mahalanobis
   gate (:mod:`.association`);
6. life cycle (fine level, spatio-temporal consistency): a track is born -- published --
   after ``confirm_hits`` associated scans if it looks like a disc of robot.radius; without
   a map also only once it has moved ``min_displacement_m`` into space the beams had seen
   free, so nothing static is published; two tracks closer than two solid objects can be
   are merged; a track dies when unseen for a timeout.

Why batched: an evaluation world runs one tracker per robot (15 to 40) every control step,
on arrays of a few dozen points, so one robot's step is a thousand numpy calls whose cost
is their overhead, not their arithmetic. Here every phase handles all robots' data at
once: the returns of robot k are one contiguous block of the points (a block boundary
always breaks a cluster), the tracks of all robots are one table sorted by owner, and
everything that pairs things up (split by tracks, gating, merging) only pairs a robot's
own. Each robot's result is the one its own tracker would give; only a robot whose gates
overlap has its optimal assignment solved on its own (:func:`.association.associate_blocks`).
Rows are gathered with ``ndarray.take``: on these small strided rows, fancy indexing costs
several times more. :class:`giant_tracker.tracker.Tracker` is the one-robot case, and the
only one that may run without a map (its accumulated background is one robot's memory of
what it saw).

Published per track: stable id (per robot), the cluster's point closest to the robot, the
world velocity and turn rate, the same velocity in the robot frame, range/bearing of the
closest point, age since birth and position/velocity standard deviations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from operator import attrgetter

import numpy as np
from giant_common.lidar_mount import LidarMount, sensor_poses

from giant_tracker import imm, kalman
from giant_tracker.association import associate_blocks
from giant_tracker.background import AccumulatedBackground, MapBackground, icp_static_fraction
from giant_tracker.ego import EgoBatch, wrap
from giant_tracker.params import TrackerParams, load_params
from giant_tracker.scan import Scan, ScanPoints, scan_to_world
from giant_tracker.segmentation import Clusters, cluster_features, segment, split_by_tracks
from giant_tracker.vec import columns, norm, run_lengths


@dataclass(frozen=True)
class TrackOutput:
    """One published dynamic track.

    point: the cluster's point closest to the robot (world frame): for a cluster seen as a
    disc of robot.radius, the disc's nearest point computed from the filtered centre (smooth,
    not tied to where a beam happened to fall); otherwise the nearest return, moved with the
    track while it coasts; centre: the filtered object centre;
    velocity: world-frame linear velocity (m/s); omega: turn rate (rad/s); velocity_robot:
    the velocity expressed in the robot's axes; range_m / bearing_rad: the closest point in
    polar coordinates relative to the robot; age_s: time since birth (confirmation);
    pos_std / vel_std: sqrt of the mean diagonal of the position / velocity covariance;
    coasting: not seen in this scan.
    """

    id: int
    point: np.ndarray
    centre: np.ndarray
    velocity: np.ndarray
    omega: float
    velocity_robot: np.ndarray
    range_m: float
    bearing_rad: float
    age_s: float
    pos_std: float
    vel_std: float
    coasting: bool


@dataclass
class StepResult:
    """What one scan produced: published tracks, the ego pose used and some counts."""

    tracks: list[TrackOutput]
    ego_pose: np.ndarray
    reset: str = ""
    n_points: int = 0
    n_static_points: int = 0
    n_clusters: int = 0


@dataclass
class TrackTable:
    """The tracks of all robots, one row each, sorted by ``owner`` (the robot's index); a
    robot's rows keep the order its own tracker would hold them in (oldest first).

    xm, Pm, mu: the IMM's per-mode states (T, modes, 5), covariances (T, modes, 5, 5) and
    mode probabilities (T, modes); x, P: the combined state (x, y, vx, vy, omega) and
    covariance; first_pos: where the track was born; hits: associated scans; born_t: time
    of confirmation (NaN while tentative); closest_offset: the cluster's point closest to
    the robot, relative to the centre; is_disc: last seen as a disc of robot.radius (else:
    any shape); free_hits: scans in which it stood where beams used to pass (no map);
    misfit_sum: sum over updates of the cluster's disc misfit.
    """

    owner: np.ndarray
    id: np.ndarray
    xm: np.ndarray
    Pm: np.ndarray
    mu: np.ndarray
    x: np.ndarray
    P: np.ndarray
    first_t: np.ndarray
    last_t: np.ndarray
    first_pos: np.ndarray
    hits: np.ndarray
    confirmed: np.ndarray
    born_t: np.ndarray
    max_disp: np.ndarray
    closest_offset: np.ndarray
    is_disc: np.ndarray
    free_hits: np.ndarray
    misfit_sum: np.ndarray

    @classmethod
    def empty(cls, modes: int = 2) -> TrackTable:
        nx, z1 = kalman.NX, np.zeros(0)
        zi = np.zeros(0, dtype=np.int64)
        zb = np.zeros(0, dtype=bool)
        return cls(zi, zi, np.zeros((0, modes, nx)), np.zeros((0, modes, nx, nx)),
                   np.zeros((0, modes)), np.zeros((0, nx)), np.zeros((0, nx, nx)), z1, z1,
                   np.zeros((0, 2)), zi, zb, z1, z1, np.zeros((0, 2)), zb, zi, z1)

    def __len__(self) -> int:
        return len(self.owner)

    def columns(self) -> tuple[np.ndarray, ...]:
        """The arrays, in field order."""
        return _track_columns(self)

    def take(self, idx: np.ndarray) -> TrackTable:
        """The rows ``idx`` (an index or mask array) as a new table."""
        if idx.dtype == bool:
            idx = idx.nonzero()[0]
        return TrackTable(*[a.take(idx, axis=0) for a in self.columns()])

    def concat(self, other: TrackTable) -> TrackTable:
        """Both tables' rows, re-sorted by owner (stably: a robot's rows in ``self`` first).

        With one side empty the other is returned as it is, not copied."""
        if len(other) == 0:
            return self
        if len(self) == 0:
            return other
        order = np.argsort(np.concatenate([self.owner, other.owner]), kind="stable")
        return TrackTable(*[np.concatenate([a, b]).take(order, axis=0)
                            for a, b in zip(self.columns(), other.columns(), strict=True)])


_track_columns = attrgetter(*(f.name for f in fields(TrackTable)))


@dataclass
class BatchResult:
    """One step of several robots' trackers.

    rows: the robots stepped (ascending); errors: robot -> why its input was refused (that
    robot was not stepped and its tracker is unchanged); per stepped robot (same order as
    rows): ego (R, 3), reset reasons, n_points, n_static, n_clusters; per published track,
    sorted by owner: the arrays of :class:`TrackOutput`'s fields.
    """

    rows: np.ndarray
    errors: dict[int, str]
    ego: np.ndarray
    reset: list[str]
    n_points: np.ndarray
    n_static: np.ndarray
    n_clusters: np.ndarray
    owner: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    id: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    point: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    centre: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    velocity_robot: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    range_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bearing_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    age_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pos_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    vel_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    coasting: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def _span(self, robot: int) -> slice:
        lo, hi = np.searchsorted(self.owner, [robot, robot + 1])
        return slice(int(lo), int(hi))

    def neighbours(self, robot: int) -> np.ndarray:
        """(K, 4) [closest point x, y, world velocity vx, vy] of robot's published tracks."""
        s = self._span(robot)
        out = np.empty((s.stop - s.start, 4))
        out[:, :2], out[:, 2:] = self.point[s], self.velocity[s]
        return out

    def result(self, robot: int) -> StepResult:
        """Robot ``robot``'s step as its own tracker reports it (ValueError: its input was
        refused; KeyError: it was not stepped)."""
        if robot in self.errors:
            raise ValueError(self.errors[robot])
        k = int(np.searchsorted(self.rows, robot))
        if k >= len(self.rows) or self.rows[k] != robot:
            raise KeyError(f"robot {robot} was not stepped")
        s = self._span(robot)
        tracks = [TrackOutput(id=i, point=pt, centre=ce, velocity=ve, omega=om,
                              velocity_robot=vr, range_m=rg, bearing_rad=br, age_s=ag,
                              pos_std=ps, vel_std=vs, coasting=co)
                  for i, pt, ce, ve, om, vr, rg, br, ag, ps, vs, co in zip(
                      self.id[s].tolist(), self.point[s], self.centre[s], self.velocity[s],
                      self.omega[s].tolist(), self.velocity_robot[s], self.range_m[s].tolist(),
                      self.bearing_rad[s].tolist(), self.age_s[s].tolist(),
                      self.pos_std[s].tolist(), self.vel_std[s].tolist(),
                      self.coasting[s].tolist(), strict=True)]
        return StepResult(tracks, self.ego[k].copy(), self.reset[k], int(self.n_points[k]),
                          int(self.n_static[k]), int(self.n_clusters[k]))


def block_pairs(a_start: np.ndarray, a_count: np.ndarray, b_start: np.ndarray,
                b_count: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All pairs (i, j) with i in block k of A and j in block k of B, block by block and
    row-major inside a block: (block (P,), i (P,), j (P,)). The pairs a robot's own
    tracker would form among its tracks and clusters, for all robots at once."""
    n = a_count * b_count
    end = n.cumsum()
    blk = np.arange(len(n)).repeat(n)
    row, col = np.divmod(np.arange(int(end[-1]) if len(n) else 0) - (end - n)[blk], b_count[blk])
    return blk, a_start[blk] + row, b_start[blk] + col


def _blocks(sorted_keys: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Start and length of each key 0..n-1's run in a sorted key array."""
    count = np.bincount(sorted_keys, minlength=n)
    return count.cumsum() - count, count


class TrackerBatch:
    """The trackers of N robots (no ROS, no simulator), stepped together.

    Each robot has its own ego filter, tracks and track ids; they share the parameters, the
    LiDAR geometry and mount and the static map. Without a map only N = 1 is supported.
    """

    def __init__(self, n: int, params: TrackerParams | None = None) -> None:
        self.n = int(n)
        self.p = params or load_params()
        self.ego = EgoBatch(self.p.ego, self.p.sensor, self.n)
        self.map: MapBackground | None = None
        b = self.p.background
        # Allocated only once accumulation starts (``recentre``), so cheap to hold.
        self.accum = AccumulatedBackground(b.accum_resolution_m, b.accum_min_hits,
                                           b.accum_half_life_s, b.accum_grid_m)
        # The tracks of the robots stepped last, and those of the others: a robot that is
        # not stepped (arrived, collided) keeps its tracks, but a step leaves them where they
        # are instead of splitting and re-merging the table around them every time.
        self._stepped = TrackTable.empty()
        self._held = TrackTable.empty()
        self.next_id = np.ones(self.n, dtype=np.int64)
        self.t = np.full(self.n, math.nan)      # NaN: no scan since the last reset
        self._model: tuple[float, imm.IMMModel] | None = None
        self.mount = LidarMount()   # the LiDAR's pose in base_link (giant_common.lidar_mount)

    # -- configuration -------------------------------------------------------------------
    def set_map(self, background: MapBackground) -> None:
        """Use a static occupancy grid (prepared as a :class:`MapBackground`) as background."""
        self.map = background

    def clear_map(self) -> None:
        """Fall back to accumulating static returns (one robot only)."""
        self.map = None

    def reset(self, robots: np.ndarray | None = None) -> None:
        """Forget tracks, ego pose and accumulated background of ``robots`` (default all);
        ids keep increasing."""
        rows = np.arange(self.n) if robots is None else np.asarray(robots, dtype=np.int64)
        self._forget(rows)
        self.ego.reset(rows)

    @property
    def tracks(self) -> TrackTable:
        """All robots' tracks, sorted by owner."""
        return self._stepped.concat(self._held)

    def _forget(self, rows: np.ndarray) -> None:
        if len(rows) == 0:
            return
        gone = np.zeros(self.n, dtype=bool)
        gone[rows] = True
        self._stepped = self._stepped.take(~gone[self._stepped.owner])
        self._held = self._held.take(~gone[self._held.owner])
        self.accum.clear()
        self.t[rows] = math.nan

    # -- the pipeline --------------------------------------------------------------------
    def step(self, t: float, scan: Scan, poses: np.ndarray, twists: np.ndarray | None = None,
             active: np.ndarray | None = None) -> BatchResult:
        """Process the scans taken at time ``t`` (s): ``scan.ranges`` (N, beams), one row per
        robot, from odometry ``poses`` (N, 3) (x, y, heading in the odometry frame) with
        odometry ``twists`` (N, 2) (v, w in the base frame) if known.

        Only robots where ``active`` (N,) is true are stepped. A robot whose pose is not 3
        finite numbers is refused (``BatchResult.errors``) and its tracker left as it was,
        as :meth:`Tracker.step` raises for it; a non-finite twist row is ignored (pose
        only). The others are stepped as their own trackers would be.
        """
        if self.map is None and self.n != 1:
            raise ValueError(f"TrackerBatch of {self.n} robots needs a map (set_map): the "
                             "accumulated background is supported for one robot only")
        n = self.n
        poses = np.asarray(poses, dtype=float)
        if poses.shape != (n, 3) or scan.ranges.ndim != 2 or len(scan.ranges) != n:
            raise ValueError(f"poses / scan.ranges: must be ({n}, 3) / ({n}, beams), got "
                             f"{poses.shape} / {scan.ranges.shape}")
        want = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        finite = np.isfinite(poses).all(axis=1)
        errors = {k: f"pose: must be 3 finite numbers (x, y, heading), got {poses[k]}"
                  for k in (want & ~finite).nonzero()[0].tolist()}
        rows = (want & finite).nonzero()[0]
        nr = len(rows)
        if twists is None:
            tw, has = np.zeros((nr, 2)), np.zeros(nr, dtype=bool)
        else:
            tw = np.asarray(twists, dtype=float).reshape(n, 2)[rows]
            has = np.isfinite(tw).all(axis=1)
        ego, Pego, why = self.ego.update(rows, t, poses[rows], tw, has)
        if any(why):
            self._forget(rows[np.array([bool(w) for w in why], dtype=bool)])
        prev = self.t[rows]
        dt = np.where(np.isnan(prev), 0.0, t - prev)
        self.t[rows] = t

        sp = self.p.scan
        sensor = ego if self.mount.centred else sensor_poses(ego, self.mount)  # exact returns
        sub = scan if nr == n else Scan(scan.ranges[rows], scan.angle_min, scan.angle_increment,
                                        scan.range_min, scan.range_max)
        pts = scan_to_world(sub, sensor, sp.max_range_m, sp.no_return_margin_m)
        background = self.map if self.map is not None else self.accum
        if self.map is None and nr:
            self.accum.recentre(ego[0, :2])

        # Predict first: without a map, returns near a confirmed track stay dynamic.
        local = np.full(n, -1, dtype=np.int64)
        local[rows] = np.arange(nr)
        if (local[self._stepped.owner] >= 0).all() and (local[self._held.owner] < 0).all():
            S, rest = self._stepped, self._held  # S is updated in place, then kept
        else:
            tracks = self.tracks
            mine = local[tracks.owner] >= 0
            S, rest = tracks.take(mine), tracks.take(~mine)
        s_rob = local[S.owner]
        Xm, Pm, mu, pos, cov = self._predict(S, dt[s_rob])

        b = self.p.background
        dist, corr = background.nearest(pts.xy, t)
        tol = b.point_tol_m + b.point_tol_range_frac * pts.rng
        static = dist <= tol
        if self.map is None and len(S) and static.any():
            conf = S.confirmed
            if conf.any():
                near = norm(pts.xy[:, None, :] - pos[None, conf], axis=2)
                static &= ~np.any(near < self.p.sensor.robot_radius + 0.1, axis=1)

        est = (S.hits >= 2).nonzero()[0]
        objects, clusters, structure = self._objects(pts, static, dist, corr, tol, background,
                                                     t, sub, pos.take(est, axis=0),
                                                     s_rob[est])
        c_rob = objects.robots()[clusters.starts]
        z, R = self._measurements(clusters, Pego.take(c_rob, axis=0))
        free = self._free_evidence(objects, clusters, t)
        matched = self._associate_update(S, s_rob, Xm, Pm, mu, pos, cov, z, R, clusters, c_rob,
                                         free, t, nr)
        stepped = self._prune(self._births(S, z, R, clusters, rows[c_rob], matched, free, t), t)
        if self.map is None and nr:
            self._accumulate(pts, static, objects, structure, clusters, matched, S, t)
            self._mark_free(sub, ego[0])
        self._stepped, self._held = stepped, rest
        return BatchResult(rows, errors, ego, why, np.bincount(pts.robots(), minlength=nr),
                           np.bincount(pts.robots()[static], minlength=nr),
                           np.bincount(c_rob, minlength=nr),
                           **self._outputs(stepped, ego, local, t))

    def _imm_model(self, dt: float) -> imm.IMMModel:
        if self._model is None or abs(self._model[0] - dt) > 1e-9:
            self._model = (dt, imm.model(self.p.kalman, dt))
        return self._model[1]

    def _predict(self, S: TrackTable, dt: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """IMM prediction of each track over its robot's ``dt`` (tracks of a robot that just
        (re)started are not predicted), and the combined position (T, 2) and its covariance
        (T, 2, 2): all that gating and splitting need (the whole combined state follows the
        update, :meth:`_associate_update`)."""
        if len(S) == 0:
            return S.xm, S.Pm, S.mu, np.zeros((0, 2)), np.zeros((0, 2, 2))
        Xm, Pm, mu = S.xm, S.Pm, S.mu
        lo, hi = float(dt.min()), float(dt.max())
        if lo == hi and lo > 0.0:  # the usual case: all robots' previous scans at one time
            Xm, Pm, mu = imm.predict(Xm, Pm, mu, lo, self._imm_model(lo))
        else:
            for d in np.unique(dt[dt > 0.0]).tolist():
                g = dt == d
                Xm[g], Pm[g], mu[g] = imm.predict(Xm[g], Pm[g], mu[g], d, self._imm_model(d))
        pos, cov = imm.combine(Xm[:, :, :2], Pm[:, :, :2, :2], mu)
        return Xm, Pm, mu, pos, cov

    def _objects(self, pts: ScanPoints, static: np.ndarray, dist: np.ndarray, corr: np.ndarray,
                 tol: np.ndarray, background: MapBackground | AccumulatedBackground, t: float,
                 scan: Scan, predicted: np.ndarray, pred_robot: np.ndarray
                 ) -> tuple[ScanPoints, Clusters, np.ndarray]:
        """Cluster the returns and keep the clusters that may be objects.

        With a map, static returns are removed before clustering, so that a robot passing a
        wall is not merged into it, and a leftover cluster near the map is tested by ICP.
        Without one, all returns are clustered and a cluster partly on the accumulated
        background is background: its other returns are a newly seen part of the same
        surface, not something moving. ``predicted`` (K, 2): predicted centres of
        established tracks (of robots ``pred_robot``), used to split runs of returns that
        cover several of them.

        Returns the points (re-ordered into runs), the object clusters and a mask over
        ``pts`` of returns judged structure (background, or too wide to be an object).
        """
        seg, b = self.p.segmentation, self.p.background
        if self.map is None:
            keep, sub = np.arange(len(pts)), pts
        else:
            keep = (~static).nonzero()[0]
            sub = pts.take(keep)
        seg_pts, starts, order = segment(sub, scan.ranges.shape[-1], scan.full_circle,
                                         seg.gap_m, seg.gap_range_frac)
        structure = np.zeros(len(pts), dtype=bool)
        if len(starts) == 0:
            return seg_pts, cluster_features(seg_pts, starts, 0.0), structure
        src = keep[order]  # index into ``pts`` of every re-ordered point
        r = self.p.sensor.robot_radius
        if seg.disc_centre:
            starts = split_by_tracks(seg_pts.xy, starts, predicted, r, seg.split_reach_m,
                                     2.0 * r + seg.split_reach_m, seg_pts.robots(), pred_robot)
        count = run_lengths(starts, len(seg_pts))
        good = np.ones(len(starts), dtype=bool)
        if self.map is None:
            share = np.add.reduceat(static[src].astype(float), starts) / count
            good &= share < b.accum_static_share
        else:
            d_ord, tol_ord = dist[src], tol[src]
            near_bg = np.minimum.reduceat((d_ord < b.icp_inlier_m).astype(np.int8), starts) > 0
            if near_bg.any():
                # ICP's share before any alignment, for all clusters at once: most of those
                # near the map lie on it already, or are too small to align.
                frac = np.add.reduceat((d_ord <= tol_ord).astype(np.int64), starts) / count
                corr_ord = corr[src]
                for c in (near_bg & (frac < 1.0) & (count >= 2)).nonzero()[0].tolist():
                    s, e = starts[c], starts[c] + count[c]
                    frac[c] = icp_static_fraction(seg_pts.xy[s:e], background, tol_ord[s:e], t,
                                                  b.icp_iterations, b.icp_max_shift_m,
                                                  b.icp_max_rot_rad, b.icp_inlier_m,
                                                  (d_ord[s:e], corr_ord[s:e]))
                good &= ~(near_bg & (frac >= b.static_fraction))
        feats = cluster_features(seg_pts, starts, r if seg.disc_centre else 0.0,
                                 scan.ranges, scan.angle_increment, scan.full_circle,
                                 scan.range_max - self.p.scan.no_return_margin_m,
                                 self.p.sensor.lidar_sigma_frac)
        wide = feats.extent > seg.max_extent_m
        bad = ~good | wide
        if bad.any():
            structure[src[bad.repeat(count)]] = True
        good &= ~wide & (count >= seg.min_points)
        return seg_pts, feats if good.all() else feats.select(good), structure

    def _measurements(self, cl: Clusters, Pego: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cluster centres and their covariances: range noise along the beam, the bearing's
        uncertainty across it, plus the ego pose's position and heading uncertainty
        (``Pego`` (C, 3, 3): that of each cluster's robot)."""
        n = len(cl)
        if n == 0:
            return np.zeros((0, 2)), np.zeros((0, 2, 2))
        floor2 = self.p.kalman.meas_floor_m ** 2
        s_along = (self.p.sensor.lidar_sigma_frac * cl.rng) ** 2 / cl.count + floor2
        s_across = (cl.rng * cl.bearing_std) ** 2 + floor2 + Pego[:, 2, 2] * cl.rng ** 2
        u = cl.bearing
        v = columns(-u[:, 1], u[:, 0])
        R = (s_along[:, None, None] * u[:, :, None] * u[:, None, :]
             + s_across[:, None, None] * v[:, :, None] * v[:, None, :])
        return cl.centre.copy(), R + Pego[:, :2, :2]

    def _free_evidence(self, objects: ScanPoints, cl: Clusters, t: float) -> np.ndarray:
        """Per cluster: do most of its returns stand where beams passed before (no map)?"""
        if self.map is not None or len(cl) == 0:
            return np.zeros(len(cl), dtype=bool)
        b = self.p.background
        # Probe behind each return, where the surface most likely is: range noise throws
        # returns of a static surface out into the free space in front of it, but the space
        # 2 sigma behind them is only free if the object itself moved there.
        depth = b.free_margin_m + 2.0 * self.p.sensor.lidar_sigma_frac * objects.rng
        probe = objects.xy + depth[:, None] * objects.dir
        seen = self.accum.seen_free(probe, t, b.free_min_count, b.free_max_static_hits)
        label = np.full(len(objects), -1)
        for c, (s, n) in enumerate(zip(cl.starts.tolist(), cl.count.tolist(), strict=True)):
            label[s:s + n] = c
        ok = label >= 0
        frac = np.bincount(label[ok], weights=seen[ok], minlength=len(cl)) / cl.count
        return frac >= 0.5

    def _mark_free(self, scan: Scan, ego: np.ndarray) -> None:
        """Record the space this scan's beams crossed (no map: one robot, row 0).

        Each beam stops short of its return by a margin covering range noise and ego-pose
        error *perpendicular to the surface it hit*: a beam grazing a wall at a shallow angle
        stops correspondingly earlier, or it would mark the space just in front of the wall
        free and the wall's next noisy returns would look like something moving in.
        """
        b, sp = self.p.background, self.p.scan
        r = scan.ranges[0]
        far = scan.range_max - sp.no_return_margin_m
        if sp.max_range_m > 0.0:
            far = min(far, sp.max_range_m)
        with np.errstate(invalid="ignore"):
            ret = np.isfinite(r) & (r >= scan.range_min) & (r < far) & (r > 0.0)
            none = np.isposinf(r) | (np.isfinite(r) & (r >= far))
        ang = ego[2] + scan.angles
        dirs = columns(np.cos(ang), np.sin(ang))
        rr = np.where(ret, r, far)
        xy = ego[:2] + rr[:, None] * dirs
        # Surface tangent from the neighbouring returns (head-on where there are none).
        nxt, prv = np.roll(xy, -1, axis=0), np.roll(xy, 1, axis=0)
        ok_n, ok_p = np.roll(ret, -1) & ret, np.roll(ret, 1) & ret
        if not scan.full_circle and len(r):
            ok_n[-1] = ok_p[0] = False
        tangent = np.where(ok_n[:, None], nxt, xy) - np.where(ok_p[:, None], prv, xy)
        tl = norm(tangent, axis=1)
        cross = np.abs(dirs[:, 0] * tangent[:, 1] - dirs[:, 1] * tangent[:, 0])
        sin_inc = np.where(tl > 1e-9, cross / np.maximum(tl, 1e-9), 1.0)
        perp = b.free_margin_m + 3.0 * self.p.sensor.lidar_sigma_frac * rr
        margin = np.where(ret, perp / np.maximum(sin_inc, 0.05), perp)
        ends = np.where(ret, r, np.where(none, far, 0.0)) - margin
        self.accum.mark_free(ego[:2], dirs, np.maximum(ends, 0.0), float(self.t[0]))

    def _associate_update(self, S: TrackTable, s_rob: np.ndarray, Xm: np.ndarray,
                          Pm: np.ndarray, mu: np.ndarray, pos: np.ndarray, cov: np.ndarray,
                          z: np.ndarray, R: np.ndarray, cl: Clusters, c_rob: np.ndarray,
                          free: np.ndarray, t: float, nr: int) -> np.ndarray:
        """Assign each robot's clusters to its predicted tracks (the IMM prediction Xm, Pm,
        mu; combined position ``pos`` and covariance ``cov``), update the matched ones and
        store every track's new state in ``S``.

        Returns, per cluster, the index of its track in ``S`` (-1 for none)."""
        matched = np.full(len(z), -1, dtype=np.int64)
        if len(S) and len(z):
            ts, tn = _blocks(s_rob, nr)
            cs, cn = _blocks(c_rob, nr)
            blk, ti, mi = block_pairs(ts, tn, cs, cn)
            nu = z.take(mi, axis=0) - pos.take(ti, axis=0)  # innovation of each pair
            dist = norm(nu, axis=1)
            a = self.p.association
            # The squared Mahalanobis distance only where the pair is near enough to be gated
            # at all (most pairs are a robot's tracks and clusters metres apart).
            near = (dist <= a.gate_max_m).nonzero()[0]
            d2 = np.full(len(ti), np.inf)
            S_near = cov.take(ti[near], axis=0) + R.take(mi[near], axis=0)
            d2[near] = kalman.quad2(nu.take(near, axis=0), kalman.inv2(S_near))
            ti, mi = associate_blocks(d2, dist, blk, ti, mi, a.gate_chi2, a.gate_max_m)
            if len(ti):
                zm = z.take(mi, axis=0)
                xu, pu, mu_u = imm.update(Xm.take(ti, axis=0), Pm.take(ti, axis=0),
                                          mu.take(ti, axis=0), zm, R.take(mi, axis=0))
                Xm[ti], Pm[ti], mu[ti] = xu, pu, mu_u
                matched[mi] = ti
                S.hits[ti] += 1
                S.last_t[ti] = t
                S.closest_offset[ti] = cl.closest.take(mi, axis=0) - zm
                S.is_disc[ti] = cl.is_disc[mi]
                S.free_hits[ti] += free[mi]
                S.misfit_sum[ti] += cl.disc_misfit[mi]
        S.xm, S.Pm, S.mu = Xm, Pm, mu
        if len(S):
            S.x, S.P = imm.combine(Xm, Pm, mu)
            S.max_disp = np.maximum(S.max_disp, norm(S.x[:, :2] - S.first_pos, axis=1))
            new = (~S.confirmed & (S.hits >= self.p.lifecycle.confirm_hits)
                   & (S.last_t == t) & self._moved_enough(S))
            S.confirmed |= new
            S.born_t[new] = t
        return matched

    def _moved_enough(self, tr: TrackTable) -> np.ndarray:
        """Per track: evidence that it is a moving object rather than a piece of background.

        With a map: off the map is enough, unless motion (``min_displacement_m``) is asked
        for too. Without one: it moved ``min_displacement_m`` and stood where beams had
        passed in ``free_space_hits`` scans. Either way, with the fleet prior
        (``disc_centre`` and ``require_disc_shape``), its returns fitted a disc of
        robot.radius on average: a piece of wall missing from the map, or whose visible end
        slides as the robot drives, is a line, not a disc.
        """
        lc = self.p.lifecycle
        ok = np.ones(len(tr), dtype=bool)
        if self.p.segmentation.disc_centre and lc.require_disc_shape:
            ok &= ~(tr.misfit_sum / tr.hits > lc.max_disc_misfit)
        if self.map is not None:
            if lc.require_motion_with_map:
                ok &= tr.max_disp >= lc.min_displacement_m
            return ok
        return ok & (tr.max_disp >= lc.min_displacement_m) & (tr.free_hits >= lc.free_space_hits)

    def _births(self, S: TrackTable, z: np.ndarray, R: np.ndarray, cl: Clusters,
                owner: np.ndarray, matched: np.ndarray, free: np.ndarray, t: float
                ) -> TrackTable:
        """``S`` with new tentative tracks of the unmatched clusters (``owner``: each
        cluster's robot), numbered per robot in cluster order."""
        new = ((matched < 0) & (cl.count >= self.p.segmentation.min_points_birth)).nonzero()[0]
        if len(new) == 0:
            return S
        k = self.p.kalman
        zn = z.take(new, axis=0)
        X0, P0 = kalman.initial(zn, R.take(new, axis=0), k.init_vel_sigma, k.init_omega_sigma)
        Xm0, Pm0, mu0 = imm.initial(X0, P0)
        own = owner[new]
        rank = np.arange(len(new)) - np.searchsorted(own, own)
        ids = self.next_id[own] + rank
        self.next_id += np.bincount(own, minlength=self.n)
        m = len(new)
        born = TrackTable(own, ids, Xm0, Pm0, mu0, X0, P0, np.full(m, t), np.full(m, t),
                          zn.copy(), np.ones(m, dtype=np.int64), np.zeros(m, dtype=bool),
                          np.full(m, math.nan), np.zeros(m), cl.closest.take(new, axis=0) - zn,
                          cl.is_disc[new].astype(bool), free[new].astype(np.int64),
                          cl.disc_misfit[new].astype(float))
        if self.p.lifecycle.confirm_hits <= 1:
            ok = self._moved_enough(born)
            born.confirmed = ok
            born.born_t = np.where(ok, t, math.nan)
        return S.concat(born)

    def _prune(self, tr: TrackTable, t: float) -> TrackTable:
        """Drop tracks unseen too long, and duplicates: two solid objects cannot have centres
        closer than ``merge_distance_m``, so of two such tracks of one robot the younger
        goes."""
        lc = self.p.lifecycle
        timeout = np.where(tr.confirmed, lc.confirmed_timeout_s, lc.tentative_timeout_s)
        alive = t - tr.last_t <= timeout
        if not alive.all():
            tr = tr.take(alive)
        if len(tr) < 2:
            return tr
        start, count = _blocks(tr.owner, self.n)
        _, ia, ib = block_pairs(start, count, start, count)
        pos = tr.x[:, :2]
        close = (ia < ib) & (norm(pos.take(ia, axis=0) - pos.take(ib, axis=0), axis=1)
                             < lc.merge_distance_m)
        if not close.any():
            return tr
        ia, ib = ia[close], ib[close]
        # Keep the confirmed, then the older (first seen earlier) of the two.
        ca, cb = tr.confirmed[ia], tr.confirmed[ib]
        a_wins = (ca & ~cb) | ((ca == cb) & (-tr.first_t[ia] >= -tr.first_t[ib]))
        keep = np.ones(len(tr), dtype=bool)
        keep[np.where(a_wins, ib, ia)] = False
        return tr.take(keep)

    def _accumulate(self, pts: ScanPoints, static: np.ndarray, objects: ScanPoints,
                    structure: np.ndarray, cl: Clusters, matched: np.ndarray,
                    assoc: TrackTable, t: float) -> None:
        """Without a map, learn the static background from this scan (one robot).

        Accumulated: returns already static, structure, and objects that a tentative track
        has followed for a while without it moving (a stationary obstacle). Never: returns
        of confirmed (moving) tracks or of clusters just seen for the first time.
        """
        add = [pts.xy[static | structure]]
        lc = self.p.lifecycle
        for c in (matched >= 0).nonzero()[0].tolist():
            k = int(matched[c])
            if assoc.confirmed[k]:
                continue
            if t - assoc.first_t[k] >= 1.0 and assoc.max_disp[k] < 0.5 * lc.min_displacement_m:
                s = cl.starts[c]
                add.append(objects.xy[s:s + cl.count[c]])
        self.accum.add(np.concatenate(add), t)

    def _outputs(self, tr: TrackTable, ego: np.ndarray, local: np.ndarray, t: float
                 ) -> dict[str, np.ndarray]:
        """The published tracks of the stepped robots: :class:`BatchResult`'s per-track
        fields (none: no track is published)."""
        lc = self.p.lifecycle
        live = (tr.confirmed & ~(t - tr.last_t > lc.output_max_coast_s)).nonzero()[0]
        if len(live) == 0:
            return {}
        owner, x, P = tr.owner[live], tr.x.take(live, axis=0), tr.P.take(live, axis=0)
        e = ego.take(local[owner], axis=0)
        c, s = np.cos(e[:, 2]), np.sin(e[:, 2])
        centre = x[:, :2].copy()
        # The nearest return, or for a disc the disc's point nearest the robot, from the
        # filtered centre (both computed for all: fewer operations than selecting).
        u = centre - e[:, :2]
        h = np.hypot(u[:, 0], u[:, 1])
        on_disc = centre - self.p.sensor.robot_radius * u / np.maximum(h, 1e-9)[:, None]
        point = np.where(tr.is_disc[live][:, None], on_disc,
                         centre + tr.closest_offset.take(live, axis=0))
        rel = point - e[:, :2]
        vel = x[:, 2:4].copy()
        return {"owner": owner, "id": tr.id[live], "point": point, "centre": centre,
                "velocity": vel, "omega": x[:, 4].copy(),
                "velocity_robot": columns(c * vel[:, 0] + s * vel[:, 1],
                                          -s * vel[:, 0] + c * vel[:, 1]),
                "range_m": np.hypot(rel[:, 0], rel[:, 1]),
                "bearing_rad": wrap(np.arctan2(rel[:, 1], rel[:, 0]) - e[:, 2]),
                "age_s": t - tr.born_t[live],
                "pos_std": np.sqrt(np.maximum(0.5 * (P[:, 0, 0] + P[:, 1, 1]), 0.0)),
                "vel_std": np.sqrt(np.maximum(0.5 * (P[:, 2, 2] + P[:, 3, 3]), 0.0)),
                "coasting": tr.last_t[live] != t}

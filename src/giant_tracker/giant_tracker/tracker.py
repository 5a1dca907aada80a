"""The detection-and-tracking pipeline of one robot: scan + odometry in, dynamic tracks out.

Per scan:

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

Published per track: stable id, the cluster's point closest to the robot, the world
velocity and turn rate, the same velocity in the robot frame, range/bearing of the closest
point, age since birth and position/velocity standard deviations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from giant_common.lidar_mount import LidarMount, sensor_poses

from giant_tracker import imm, kalman
from giant_tracker.association import associate
from giant_tracker.background import AccumulatedBackground, MapBackground, icp_static_fraction
from giant_tracker.ego import EgoFilter, wrap
from giant_tracker.params import TrackerParams, load_params
from giant_tracker.scan import Scan, ScanPoints, scan_to_world
from giant_tracker.segmentation import Clusters, cluster_features, segment, split_by_tracks
from giant_tracker.vec import columns, diff1, norm


@dataclass
class Track:
    """Internal state of one track (tentative until confirmed)."""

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


class Tracker:
    """Detection and tracking of dynamic clusters for one robot (no ROS, no simulator)."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.p = params or load_params()
        self.ego = EgoFilter(self.p.ego, self.p.sensor)
        self.map: MapBackground | None = None
        b = self.p.background
        self.accum = AccumulatedBackground(b.accum_resolution_m, b.accum_min_hits,
                                           b.accum_half_life_s, b.accum_grid_m)
        self.tracks: list[Track] = []
        self.next_id = 1
        self.t: float | None = None
        self._model: tuple[float, imm.IMMModel] | None = None
        self.mount = LidarMount()   # the LiDAR's pose in base_link (giant_common.lidar_mount)

    # -- configuration -------------------------------------------------------------------
    def set_map(self, data: np.ndarray | MapBackground, resolution: float = 0.0,
                origin: tuple[float, float] = (0.0, 0.0)) -> None:
        """Use a static occupancy grid as background (ROS layout, row 0 at origin y).

        A prepared :class:`MapBackground` may be passed instead, so that the trackers of
        many robots share one distance transform of the same map.
        """
        if isinstance(data, MapBackground):
            self.map = data
        else:
            self.map = MapBackground(data, resolution, origin,
                                     self.p.background.occupied_threshold)

    def clear_map(self) -> None:
        """Fall back to accumulating static returns."""
        self.map = None

    def reset(self) -> None:
        """Forget tracks, ego pose and accumulated background (ids keep increasing)."""
        self.tracks = []
        self.ego.reset()
        self.accum.clear()
        self.t = None

    @property
    def uses_map(self) -> bool:
        return self.map is not None

    # -- the pipeline --------------------------------------------------------------------
    def step(self, t: float, scan: Scan, pose: np.ndarray, twist: np.ndarray | None = None
             ) -> StepResult:
        """Process one scan taken at time ``t`` (s) from odometry ``pose`` (x, y, heading in
        the odometry frame) with odometry ``twist`` (v, w in the base frame) if known."""
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,) or not all(map(math.isfinite, pose.tolist())):
            raise ValueError(f"pose: must be 3 finite numbers (x, y, heading), got {pose}")
        if twist is not None:
            twist = np.asarray(twist, dtype=float)
            if twist.shape != (2,) or not all(map(math.isfinite, twist.tolist())):
                twist = None
        ego, Pego, why = self.ego.update(t, pose, twist)
        if why:
            self.tracks = []
            self.accum.clear()
            self.t = None
        dt = 0.0 if self.t is None else t - self.t
        self.t = t

        sp = self.p.scan
        sensor = ego if self.mount.centred else sensor_poses(ego, self.mount)  # exact returns
        pts = scan_to_world(scan, sensor, sp.max_range_m, sp.no_return_margin_m)
        background = self.map if self.map is not None else self.accum
        if self.map is None:
            self.accum.recentre(ego[:2])

        # Predict first: without a map, returns near a confirmed track stay dynamic.
        nx = kalman.NX
        if self.tracks:
            # np.array of a list of equal-shape arrays = np.stack, several times faster
            Xm = np.array([tr.xm for tr in self.tracks])
            Pm = np.array([tr.Pm for tr in self.tracks])
            mu = np.array([tr.mu for tr in self.tracks])
            if dt > 0.0:
                Xm, Pm, mu = imm.predict(Xm, Pm, mu, dt, self._imm_model(dt))
            X, P = imm.combine(Xm, Pm, mu)
        else:
            Xm, Pm, mu = np.zeros((0, 2, nx)), np.zeros((0, 2, nx, nx)), np.zeros((0, 2))
            X, P = np.zeros((0, nx)), np.zeros((0, nx, nx))

        b = self.p.background
        dist, _ = background.nearest(pts.xy, t)
        tol = b.point_tol_m + b.point_tol_range_frac * pts.rng
        static = dist <= tol
        if self.map is None and len(self.tracks) and static.any():
            conf = np.array([tr.confirmed for tr in self.tracks])
            if conf.any():
                near = norm(pts.xy[:, None, :] - X[None, conf, :2], axis=2)
                static &= ~np.any(near < self.p.sensor.robot_radius + 0.1, axis=1)

        est = np.array([tr.hits >= 2 for tr in self.tracks], dtype=bool)
        objects, clusters, structure = self._objects(pts, static, dist, tol, background, t,
                                                     scan, X[est, :2])
        z, R = self._measurements(clusters, Pego)
        free = self._free_evidence(objects, clusters, t)
        matched = self._associate_update(Xm, Pm, mu, X, P, z, R, clusters, free, t)
        assoc_tracks = list(self.tracks)
        self._births(z, R, clusters, matched, free, t)
        self._prune(t)
        if self.map is None:
            self._accumulate(pts, static, objects, structure, clusters, matched, assoc_tracks, t)
            self._mark_free(scan, ego)
        out = self._outputs(ego, t)
        return StepResult(out, ego, why, len(pts), int(static.sum()), len(clusters))

    def _objects(self, pts: ScanPoints, static: np.ndarray, dist: np.ndarray, tol: np.ndarray,
                 background: MapBackground | AccumulatedBackground, t: float, scan: Scan,
                 predicted: np.ndarray) -> tuple[ScanPoints, Clusters, np.ndarray]:
        """Cluster the returns and keep the clusters that may be objects.

        With a map, static returns are removed before clustering, so that a robot passing a
        wall is not merged into it, and a leftover cluster near the map is tested by ICP.
        Without one, all returns are clustered and a cluster partly on the accumulated
        background is background: its other returns are a newly seen part of the same
        surface, not something moving. ``predicted`` (K, 2): predicted centres of
        established tracks, used to split runs of returns that cover several of them.

        Returns the points (re-ordered into runs), the object clusters and a mask over
        ``pts`` of returns judged structure (background, or too wide to be an object).
        """
        seg, b = self.p.segmentation, self.p.background
        if self.map is None:
            keep, sub = np.arange(len(pts)), pts
        else:
            keep = (~static).nonzero()[0]
            sub = ScanPoints(pts.xy[keep], pts.beam[keep], pts.rng[keep], pts.dir[keep],
                             pts.origin)
        seg_pts, starts, order = segment(sub, len(scan.ranges), scan.full_circle, seg.gap_m,
                                         seg.gap_range_frac)
        structure = np.zeros(len(pts), dtype=bool)
        if len(starts) == 0:
            return seg_pts, cluster_features(seg_pts, starts, 0.0), structure
        src = keep[order]  # index into ``pts`` of every re-ordered point
        r = self.p.sensor.robot_radius
        if seg.disc_centre:
            starts = split_by_tracks(seg_pts.xy, starts, predicted, r, seg.split_reach_m,
                                     2.0 * r + seg.split_reach_m)
        count = diff1(np.append(starts, len(seg_pts)))
        good = np.ones(len(starts), dtype=bool)
        if self.map is None:
            share = np.add.reduceat(static[src].astype(float), starts) / count
            good &= share < b.accum_static_share
        else:
            d_ord, tol_ord = dist[src], tol[src]
            near_bg = np.minimum.reduceat((d_ord < b.icp_inlier_m).astype(np.int8), starts) > 0
            for c in near_bg.nonzero()[0].tolist():
                s, e = starts[c], starts[c] + count[c]
                frac = icp_static_fraction(seg_pts.xy[s:e], background, tol_ord[s:e], t,
                                           b.icp_iterations, b.icp_max_shift_m,
                                           b.icp_max_rot_rad, b.icp_inlier_m)
                if frac >= b.static_fraction:
                    good[c] = False
        feats = cluster_features(seg_pts, starts, r if seg.disc_centre else 0.0,
                                 scan.ranges, scan.angle_increment, scan.full_circle,
                                 scan.range_max - self.p.scan.no_return_margin_m,
                                 self.p.sensor.lidar_sigma_frac)
        wide = feats.extent > seg.max_extent_m
        bad = ~good | wide
        if bad.any():
            structure[src[np.repeat(bad, count)]] = True
        good &= ~wide & (count >= seg.min_points)
        return seg_pts, feats if good.all() else feats.select(good), structure

    def _measurements(self, cl: Clusters, Pego: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cluster centres and their covariances: range noise along the beam, the bearing's
        uncertainty across it, plus the ego pose's position and heading uncertainty."""
        n = len(cl)
        if n == 0:
            return np.zeros((0, 2)), np.zeros((0, 2, 2))
        floor2 = self.p.kalman.meas_floor_m ** 2
        s_along = (self.p.sensor.lidar_sigma_frac * cl.rng) ** 2 / cl.count + floor2
        s_across = (cl.rng * cl.bearing_std) ** 2 + floor2 + Pego[2, 2] * cl.rng ** 2
        u = cl.bearing
        v = columns(-u[:, 1], u[:, 0])
        R = (s_along[:, None, None] * u[:, :, None] * u[:, None, :]
             + s_across[:, None, None] * v[:, :, None] * v[:, None, :])
        return cl.centre.copy(), R + Pego[None, :2, :2]

    def _imm_model(self, dt: float) -> imm.IMMModel:
        if self._model is None or abs(self._model[0] - dt) > 1e-9:
            self._model = (dt, imm.model(self.p.kalman, dt))
        return self._model[1]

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
        """Record the space this scan's beams crossed.

        Each beam stops short of its return by a margin covering range noise and ego-pose
        error *perpendicular to the surface it hit*: a beam grazing a wall at a shallow angle
        stops correspondingly earlier, or it would mark the space just in front of the wall
        free and the wall's next noisy returns would look like something moving in.
        """
        b, sp = self.p.background, self.p.scan
        r = scan.ranges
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
        self.accum.mark_free(ego[:2], dirs, np.maximum(ends, 0.0), self.t or 0.0)

    def _associate_update(self, Xm: np.ndarray, Pm: np.ndarray, mu: np.ndarray, X: np.ndarray,
                          P: np.ndarray, z: np.ndarray, R: np.ndarray, cl: Clusters,
                          free: np.ndarray, t: float) -> np.ndarray:
        """Assign clusters to the predicted tracks (combined IMM prediction X, P), update the
        matched ones and store every track's new state.

        Returns, per cluster, the index of its track (-1 for none)."""
        matched = np.full(len(z), -1, dtype=np.int64)
        if len(self.tracks) and len(z):
            d2 = kalman.mahalanobis2(X, P, z, R)
            dist = norm(X[:, None, :2] - z[None], axis=2)
            a = self.p.association
            pairs, _, _ = associate(d2, dist, a.gate_chi2, a.gate_max_m)
            if len(pairs):
                ti, mi = pairs[:, 0], pairs[:, 1]
                xu, pu, mu_u = imm.update(Xm[ti], Pm[ti], mu[ti], z[mi], R[mi])
                Xm[ti], Pm[ti], mu[ti] = xu, pu, mu_u
                X[ti], P[ti] = imm.combine(xu, pu, mu_u)
                matched[mi] = ti
                offset = cl.closest[mi] - z[mi]
                is_disc, seen_free = cl.is_disc[mi].tolist(), free[mi].tolist()
                misfit = cl.disc_misfit[mi].tolist()
                for j, k in enumerate(ti.tolist()):
                    tr = self.tracks[k]
                    tr.hits += 1
                    tr.last_t = t
                    tr.closest_offset = offset[j]
                    tr.is_disc = bool(is_disc[j])
                    tr.free_hits += int(seen_free[j])
                    tr.misfit_sum += float(misfit[j])
        confirm_hits = self.p.lifecycle.confirm_hits
        for tr, xm, pm, m, x, p in zip(self.tracks, Xm, Pm, mu, X, P, strict=True):
            tr.xm, tr.Pm, tr.mu, tr.x, tr.P = xm, pm, m, x, p
            d = x[:2] - tr.first_pos
            # = np.linalg.norm(d) (which is sqrt(d.dot(d)) for a vector), minus its overhead
            tr.max_disp = max(tr.max_disp, math.sqrt(d.dot(d)))
            if not tr.confirmed and tr.hits >= confirm_hits and (
                    tr.last_t == t) and self._moved_enough(tr):
                tr.confirmed = True
                tr.born_t = t
        return matched

    def _moved_enough(self, tr: Track) -> bool:
        """Evidence that a track is a moving object rather than a piece of the background.

        With a map: off the map is enough, unless motion (``min_displacement_m``) is asked
        for too. Without one: it moved ``min_displacement_m`` and stood where beams had
        passed in ``free_space_hits`` scans. Either way, with the fleet prior
        (``disc_centre`` and ``require_disc_shape``), its returns fitted a disc of
        robot.radius on average: a piece of wall missing from the map, or whose visible end
        slides as the robot drives, is a line, not a disc.
        """
        lc = self.p.lifecycle
        if self.p.segmentation.disc_centre and lc.require_disc_shape \
                and tr.misfit_sum / tr.hits > lc.max_disc_misfit:
            return False
        if self.map is not None:
            return not lc.require_motion_with_map or tr.max_disp >= lc.min_displacement_m
        return tr.max_disp >= lc.min_displacement_m and tr.free_hits >= lc.free_space_hits

    def _births(self, z: np.ndarray, R: np.ndarray, cl: Clusters, matched: np.ndarray,
                free: np.ndarray, t: float) -> None:
        new = ((matched < 0) & (cl.count >= self.p.segmentation.min_points_birth)).nonzero()[0]
        if len(new) == 0:
            return
        k = self.p.kalman
        X0, P0 = kalman.initial(z[new], R[new], k.init_vel_sigma, k.init_omega_sigma)
        Xm0, Pm0, mu0 = imm.initial(X0, P0)
        for j, m in enumerate(new.tolist()):
            tr = Track(self.next_id, Xm0[j], Pm0[j], mu0[j], X0[j], P0[j], t, t, z[m].copy(),
                       closest_offset=cl.closest[m] - z[m], is_disc=bool(cl.is_disc[m]),
                       free_hits=int(free[m]), misfit_sum=float(cl.disc_misfit[m]))
            self.next_id += 1
            if self.p.lifecycle.confirm_hits <= 1 and self._moved_enough(tr):
                tr.confirmed, tr.born_t = True, t
            self.tracks.append(tr)

    def _prune(self, t: float) -> None:
        """Drop tracks unseen too long, and duplicates: two solid objects cannot have centres
        closer than ``merge_distance_m``, so of two such tracks the younger goes."""
        lc = self.p.lifecycle
        self.tracks = [tr for tr in self.tracks if t - tr.last_t <= (
            lc.confirmed_timeout_s if tr.confirmed else lc.tentative_timeout_s)]
        if len(self.tracks) < 2:
            return
        xy = np.array([tr.x[:2] for tr in self.tracks])
        d = norm(xy[:, None] - xy[None], axis=2)
        ia, ib = (d < lc.merge_distance_m).nonzero()
        upper = ia < ib  # each pair once, in the row-major order of np.argwhere(np.triu(..))
        if not upper.any():
            return
        drop = set()
        for a, b in zip(ia[upper].tolist(), ib[upper].tolist(), strict=True):
            ta, tb = self.tracks[a], self.tracks[b]
            # Keep the confirmed, then the older (first seen earlier) of the two.
            key_a, key_b = (ta.confirmed, -ta.first_t), (tb.confirmed, -tb.first_t)
            drop.add(b if key_a >= key_b else a)
        self.tracks = [tr for k, tr in enumerate(self.tracks) if k not in drop]

    def _accumulate(self, pts: ScanPoints, static: np.ndarray, objects: ScanPoints,
                    structure: np.ndarray, cl: Clusters, matched: np.ndarray,
                    assoc_tracks: list[Track], t: float) -> None:
        """Without a map, learn the static background from this scan.

        Accumulated: returns already static, structure, and objects that a tentative track
        has followed for a while without it moving (a stationary obstacle). Never: returns
        of confirmed (moving) tracks or of clusters just seen for the first time.
        """
        add = [pts.xy[static | structure]]
        lc = self.p.lifecycle
        for c in (matched >= 0).nonzero()[0].tolist():
            tr = assoc_tracks[int(matched[c])]
            if tr.confirmed:
                continue
            if t - tr.first_t >= 1.0 and tr.max_disp < 0.5 * lc.min_displacement_m:
                s = cl.starts[c]
                add.append(objects.xy[s:s + cl.count[c]])
        self.accum.add(np.concatenate(add), t)

    def _outputs(self, ego: np.ndarray, t: float) -> list[TrackOutput]:
        """The published tracks; the arithmetic is done for all of them at once (the same
        element-wise operations as one track at a time, so the same numbers)."""
        lc = self.p.lifecycle
        live = [tr for tr in self.tracks
                if tr.confirmed and not t - tr.last_t > lc.output_max_coast_s]
        if not live:
            return []
        c, s = math.cos(ego[2]), math.sin(ego[2])
        x = np.array([tr.x for tr in live])
        centre = x[:, :2].copy()
        disc = np.array([tr.is_disc for tr in live])
        point = centre + np.array([tr.closest_offset for tr in live])  # the nearest return ...
        if disc.any():  # ... or the disc's point nearest the robot, from the filtered centre
            u = centre[disc] - ego[:2]
            h = np.hypot(u[:, 0], u[:, 1])
            point[disc] = centre[disc] - self.p.sensor.robot_radius * u / np.maximum(
                h, 1e-9)[:, None]
        rel = point - ego[:2]
        vel = x[:, 2:4].copy()
        vel_robot = np.stack([c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1]],
                             axis=1)
        rng = np.hypot(rel[:, 0], rel[:, 1]).tolist()
        P = np.array([tr.P for tr in live])
        pos_var = (0.5 * (P[:, 0, 0] + P[:, 1, 1])).tolist()
        vel_var = (0.5 * (P[:, 2, 2] + P[:, 3, 3])).tolist()
        omega = x[:, 4].tolist()
        heading = ego[2]
        return [TrackOutput(
            id=tr.id, point=pt, centre=ce, velocity=ve, omega=om, velocity_robot=vr, range_m=rg,
            bearing_rad=wrap(math.atan2(ry, rx) - heading), age_s=t - tr.born_t,
            pos_std=math.sqrt(max(pv, 0.0)), vel_std=math.sqrt(max(vv, 0.0)),
            coasting=tr.last_t != t)
            for tr, pt, ce, ve, om, vr, rg, (rx, ry), pv, vv in zip(
                live, point, centre, vel, omega, vel_robot, rng, rel.tolist(), pos_var, vel_var,
                strict=True)]


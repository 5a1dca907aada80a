"""The GIANT observation ``o = [o_z, o_g, o_v, o_gp, o_C]``: one module for training, evaluation
and the node, so the policy sees bit-identical inputs wherever it runs.

Everything here is numpy and batched over robots (training steps 64 worlds x 16 robots at
once; the node batches all robots of its process); a single robot is a batch of one.

Layout (``LAYOUT_VERSION``; bump it when anything below changes, models record it):

============ =============== ============================================================
input name   shape           features (all float32)
============ =============== ============================================================
``scans``    (B, F, beams)   o_z: the last F = 3 scans resampled to the model's LiDAR
                             (120 beams, 360 deg, 3.5 m), divided by range_max -> [0, 1];
                             no return = 1. Frame -1 is the current scan, 0 the oldest.
``goal``     (B, 3)          o_g: final goal in local polar coordinates
                             (min(r, clip) / range_max, cos(theta), sin(theta))
``velocity`` (B, 2)          o_v: (v / v_max, w / w_max) of the robot itself
``path``     (B, 5)          o_gp: running target (min(r, clip) / range_max, cos, sin) and
                             the path's direction at the target relative to the heading
                             (cos(phi), sin(phi)); absent in the ``no_gp`` variant
``nodes``    (B, K, 5)       o_C: one node per dynamic neighbour, nearest first: closest
                             point (r / range_max, cos, sin), velocity in the robot frame
                             (vx / v_max, vy / v_max); padded rows are zero; K is free
``mask``     (B, K)          1 for a real node, 0 for padding (``nodes``/``mask`` are absent
                             in the ``no_gnn`` variant)
============ =============== ============================================================

Output ``action`` (B, 2): the policy's deterministic (mean) action in normalised units,
v in (0, 1) and w in (-1, 1); ``action_to_command`` scales it by the robot limits.

Why angles are (cos, sin) and not raw radians: polar coordinates as in the paper, but a goal
passing behind the robot would jump from +pi to -pi; the unit vector is continuous there.
Why distances are clipped: training worlds are 10 m, evaluation worlds 15 m; beyond
``goal_distance_clip`` only the direction matters locally and the network never sees a
distance it was not trained on.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from giant_common.lidar_beams import beam_layout
from giant_common.robot import LidarParams, shared_params

from giant_common.config import ConfigError
from giant_local_nav.params import local_nav_params
from giant_local_nav.variants import BY_KEY, check_variant

LAYOUT_VERSION = 1
"""Version of the observation layout above; stored in every exported model."""

GOAL_FEATURES = 3
VELOCITY_FEATURES = 2
PATH_FEATURES = 5
NODE_FEATURES = 5

OUTPUT_NAME = "action"

METADATA_PREFIX = "giant."


def input_names(variant: str) -> tuple[str, ...]:
    """The model inputs of the GIANT ``variant``, in the order the network takes them (the
    variant table's)."""
    return BY_KEY[check_variant(variant)].inputs


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angle(s) wrapped to [-pi, pi)."""
    return np.mod(np.asarray(a) + math.pi, 2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class ObservationConfig:
    """Everything that fixes the observation layout (and therefore a trained model).

    Built from ``robot.yaml`` (LiDAR, limits, horizon) and ``local_nav.yaml`` by ``default()``.
    """

    beams: int
    fov_deg: float
    range_max: float
    frames: int
    horizon: int
    goal_distance_clip: float
    max_neighbours: int
    v_max: float
    w_max: float
    layout_version: int = LAYOUT_VERSION
    path_window: int = 0    # how the running target is tracked, not part of a model's layout

    def __post_init__(self) -> None:
        if self.frames < 1:
            raise ConfigError(f"lidar.frames must be >= 1, got {self.frames}")
        if self.horizon < 0:
            raise ConfigError(f"episode.path_horizon must be >= 0, got {self.horizon}")
        if self.path_window < 0:
            raise ConfigError(f"episode.path_window must be >= 0 (0 = whole path), got "
                              f"{self.path_window}")
        if self.v_max <= 0.0 or self.w_max <= 0.0:
            raise ConfigError(f"robot.v_max and robot.w_max must be > 0, got "
                              f"{self.v_max}, {self.w_max}")
        _ = self.lidar  # validates beams, field of view and range

    @classmethod
    def default(cls) -> ObservationConfig:
        """The configuration from the workspace YAML files."""
        sp = shared_params()
        lp = local_nav_params()
        return cls(beams=sp.lidar.beams, fov_deg=sp.lidar.fov_deg, range_max=sp.lidar.range_max,
                   frames=sp.lidar.frames, horizon=sp.episode.path_horizon,
                   goal_distance_clip=lp.goal_distance_clip, max_neighbours=lp.max_neighbours,
                   v_max=sp.robot.v_max, w_max=sp.robot.w_max,
                   path_window=sp.episode.path_window)

    @property
    def lidar(self) -> LidarParams:
        """The model's LiDAR as the simulator's spec (same beam layout)."""
        return LidarParams(beams=self.beams, fov_deg=self.fov_deg, range_max=self.range_max,
                           frames=self.frames)

    @property
    def neighbour_range(self) -> float:
        """Neighbours farther than the LiDAR range are not in o_C (the paper: 'within range')."""
        return self.range_max

    def input_shapes(self, variant: str) -> dict[str, tuple[int | str, ...]]:
        """Input name -> shape; ``"batch"`` and ``"neighbours"`` are the free dimensions."""
        return self.shapes_of(input_names(variant))

    def shapes_of(self, names: Iterable[str]) -> dict[str, tuple[int | str, ...]]:
        """The shapes of the inputs ``names``, in their order, in this layout."""
        shapes: dict[str, tuple[int | str, ...]] = {
            "scans": ("batch", self.frames, self.beams),
            "goal": ("batch", GOAL_FEATURES),
            "velocity": ("batch", VELOCITY_FEATURES),
            "path": ("batch", PATH_FEATURES),
            "nodes": ("batch", "neighbours", NODE_FEATURES),
            "mask": ("batch", "neighbours"),
        }
        return {n: shapes[n] for n in names}

    def metadata(self, variant: str) -> dict[str, str]:
        """What a model must agree on with its user; stored in the ONNX ``metadata_props``."""
        check_variant(variant)
        values = {
            "layout_version": self.layout_version, "variant": variant, "beams": self.beams,
            "fov_deg": self.fov_deg, "range_max": self.range_max, "frames": self.frames,
            "horizon": self.horizon, "goal_distance_clip": self.goal_distance_clip,
            "v_max": self.v_max, "w_max": self.w_max,
        }
        return {METADATA_PREFIX + k: str(v) for k, v in values.items()}

    def metadata_mismatches(self, metadata: dict[str, str], variant: str) -> list[str]:
        """Human-readable differences between a model's metadata and this configuration."""
        problems = []
        for key, want in self.metadata(variant).items():
            name = key[len(METADATA_PREFIX):]
            got = metadata.get(key)
            if got is None:
                problems.append(f"{name}: missing in the model (expected {want})")
                continue
            try:
                same = math.isclose(float(got), float(want), rel_tol=1e-9, abs_tol=1e-12)
            except ValueError:
                same = got == want
            if not same:
                problems.append(f"{name}: model {got}, expected {want}")
        return problems


# --------------------------------------------------------------------------- polar geometry


def to_local_polar(points: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points -> (range, bearing) from robots at ``poses`` (x, y, yaw).

    ``points`` (..., 2) and ``poses`` (..., 3) broadcast against each other; the bearing is
    counter-clockwise from the heading, in [-pi, pi).
    """
    points = np.asarray(points, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    dx = points[..., 0] - poses[..., 0]
    dy = points[..., 1] - poses[..., 1]
    return np.hypot(dx, dy), wrap_angle(np.arctan2(dy, dx) - poses[..., 2])


def world_to_robot(vectors: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Rotate world-frame vectors (..., 2) into the robot frame (x forward, y left)."""
    vectors = np.asarray(vectors, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = vectors[..., 0], vectors[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y], axis=-1)


def _polar_features(r: np.ndarray, theta: np.ndarray, clip: float, scale: float,
                    width: int = 3) -> np.ndarray:
    """(min(r, clip) / scale, cos, sin) in the first three of ``width`` float32 columns."""
    out = np.empty(np.shape(r) + (width,), dtype=np.float32)
    out[..., 0] = np.minimum(r, clip) / scale
    out[..., 1] = np.cos(theta)
    out[..., 2] = np.sin(theta)
    return out


# --------------------------------------------------------------------------- scans


@dataclass(frozen=True)
class _ResamplePlan:
    """Precomputed mapping of one sensor geometry onto the model's beams."""

    src: np.ndarray          # sensor beam indices, grouped by model sector
    starts: np.ndarray       # start of each group in ``src``
    sectors: np.ndarray      # model beam of each group
    fill_dst: np.ndarray     # empty model sectors inside the sensor's field of view ...
    fill_src: np.ndarray     # ... take the angularly nearest sensor beam
    identity: bool


class ScanResampler:
    """Turns a scan of any beam count, field of view and range into the model's o_z frame.

    The rule, applied per scan:

    1. Cleaning (REP 117): NaN, +inf, readings above the sensor's ``range_max`` or below its
       ``range_min`` are "no return"; -inf ("too close to measure") is range 0.
    2. Each model beam owns the angular sector of one model increment centred on it
       (3 degrees for 120 beams over 360). Its range is the MINIMUM of the sensor returns in
       that sector: downsampling keeps the nearest obstacle, so thin things do not vanish.
    3. A sector with no sensor beam (the sensor is coarser than the model) takes the
       angularly nearest sensor beam if one lies within one sensor increment; a sector
       outside the sensor's field of view (the back of a 270-degree LiDAR) reads "no return".
    4. No return reads the model's range_max; everything is clipped to [0, range_max].

    A scan that already has the model's layout (the simulator's) is copied unchanged.
    Plans are cached per sensor geometry, so real sensors pay for step 2's bookkeeping once.
    """

    def __init__(self, cfg: ObservationConfig) -> None:
        self.cfg = cfg
        self._a0, self._inc, self._full = beam_layout(cfg.lidar)
        self._plans: dict[tuple[int, float, float], _ResamplePlan] = {}
        # computed once: the collision shield asks for them on every control step
        self._angles = self._a0 + self._inc * np.arange(cfg.beams)
        self._angles.flags.writeable = False

    def model_angles(self) -> np.ndarray:
        """Model beam angles relative to the heading (the simulator's layout; read-only)."""
        return self._angles

    def _plan(self, n: int, angle_min: float, increment: float) -> _ResamplePlan:
        key = (n, angle_min, increment)
        plan = self._plans.get(key)
        if plan is not None:
            return plan
        if not math.isfinite(angle_min):
            raise ValueError(f"angle_min must be finite, got {angle_min}")
        if not math.isfinite(increment) or increment == 0.0:
            raise ValueError(f"angle_increment must be finite and non-zero, got {increment}")
        beams = self.cfg.beams
        angles = angle_min + increment * np.arange(n)
        if self._full:
            u = np.mod(angles - self._a0 + 0.5 * self._inc, 2.0 * math.pi) / self._inc
            sector = np.floor(u).astype(np.int64) % beams
        else:
            u = (wrap_angle(angles) - self._a0) / self._inc
            sector = np.floor(u + 0.5).astype(np.int64)
            sector[(sector < 0) | (sector >= beams)] = -1
        inside = np.flatnonzero(sector >= 0)
        src = inside[np.argsort(sector[inside], kind="stable")]
        sectors, starts = np.unique(sector[src], return_index=True)
        empty = np.setdiff1d(np.arange(beams), sectors)
        if len(empty):
            gap = np.abs(wrap_angle(angles[None, :] - self.model_angles()[empty, None]))
            nearest = np.argmin(gap, axis=1)
            covered = gap[np.arange(len(empty)), nearest] <= abs(increment) + 1e-9
            fill_dst, fill_src = empty[covered], nearest[covered]
        else:
            fill_dst = fill_src = np.zeros(0, dtype=np.int64)
        identity = (n == beams and len(sectors) == beams
                    and bool(np.all(src == np.arange(beams))))
        plan = _ResamplePlan(src, starts, sectors, fill_dst, fill_src, identity)
        if len(self._plans) >= 16:
            self._plans.pop(next(iter(self._plans)))
        self._plans[key] = plan
        return plan

    def check(self, ranges: np.ndarray, angle_min: float, angle_increment: float,
              range_min: float, range_max: float) -> np.ndarray:
        """Validate one scan's geometry (ValueError naming the field); returns float32 ranges."""
        r = np.asarray(ranges, dtype=np.float32)
        if r.ndim < 1 or r.shape[-1] == 0:
            raise ValueError("ranges: a scan needs at least one beam")
        if not (math.isfinite(range_max) and range_max > 0.0):
            raise ValueError(f"range_max must be finite and > 0, got {range_max}")
        if not (math.isfinite(range_min) and 0.0 <= range_min < range_max):
            raise ValueError(f"range_min must be in [0, range_max), got {range_min}")
        self._plan(r.shape[-1], float(angle_min), float(angle_increment))
        return r

    def __call__(self, ranges: np.ndarray, angle_min: float, angle_increment: float,
                 range_min: float, range_max: float) -> np.ndarray:
        """Resample ``ranges`` (..., n) to (..., beams) metres; leading axes are kept.

        Raises ValueError naming the field for a geometry that cannot be a scan.
        """
        r = self.check(ranges, angle_min, angle_increment, range_min, range_max)
        return self.resample_checked(r, angle_min, angle_increment, range_min, range_max)

    def resample_checked(self, r: np.ndarray, angle_min: float, angle_increment: float,
                         range_min: float, range_max: float) -> np.ndarray:
        """``__call__`` for float32 ranges that ``check`` has already accepted (the
        controller checks each scan on arrival and resamples at the next step)."""
        plan = self._plan(r.shape[-1], float(angle_min), float(angle_increment))
        no_return = np.float32(self.cfg.range_max)
        good = (r >= range_min) & (r <= range_max)      # False for NaN and +-inf
        clean = np.where(good, r, no_return)
        if not good.all():
            clean[r == -np.inf] = 0.0                    # REP 117: too close to measure
        if plan.identity:
            out = clean
        else:
            out = np.full(r.shape[:-1] + (self.cfg.beams,), no_return, dtype=np.float32)
            if len(plan.src):
                out[..., plan.sectors] = np.minimum.reduceat(clean[..., plan.src], plan.starts,
                                                             axis=-1)
            out[..., plan.fill_dst] = clean[..., plan.fill_src]
        return np.minimum(out, no_return, out=out)


class ScanHistory:
    """The last ``frames`` resampled scans of each of ``n`` robots (metres).

    A robot's first scan (or the first after ``reset``) fills every frame, so the temporal
    encoder sees a still world instead of a jump from zeros at the start of an episode.
    """

    def __init__(self, n: int, cfg: ObservationConfig) -> None:
        self.frames = np.zeros((n, cfg.frames, cfg.beams), dtype=np.float32)
        self.filled = np.zeros(n, dtype=bool)

    def push(self, scans: np.ndarray,
             robots: int | np.ndarray | Iterable[int] | None = None) -> None:
        """Append one scan (m, beams) for ``robots`` (m indices, one index, or all if None)."""
        if isinstance(robots, int | np.integer):
            f = self.frames[robots]                     # a view: one robot, the node's case
            scan = np.asarray(scans, dtype=np.float32).reshape(f.shape[1])
            if self.filled[robots]:
                f[:-1] = f[1:]
                f[-1] = scan
            else:
                f[:] = scan
                self.filled[robots] = True
            return
        idx = (np.arange(len(self.frames)) if robots is None
               else np.asarray(list(robots) if not isinstance(robots, np.ndarray) else robots,
                               dtype=np.int64))
        scans = np.asarray(scans, dtype=np.float32).reshape(len(idx), self.frames.shape[2])
        f = self.frames[idx]
        f[:, :-1] = f[:, 1:]
        f[:, -1] = scans
        fresh = ~self.filled[idx]
        f[fresh] = scans[fresh][:, None, :]
        self.frames[idx] = f
        self.filled[idx] = True

    def reset(self, robots: np.ndarray | Iterable[int] | None = None) -> None:
        """Forget the history of ``robots`` (all when None), e.g. at an episode reset."""
        if robots is None:
            self.filled[:] = False
        else:
            self.filled[np.asarray(list(robots) if not isinstance(robots, np.ndarray) else robots,
                                   dtype=np.int64)] = False


def scan_features(frames: np.ndarray, cfg: ObservationConfig) -> np.ndarray:
    """o_z: frames (B, F, beams) in metres -> ranges / range_max in [0, 1]."""
    return np.clip(np.asarray(frames, dtype=np.float32) / np.float32(cfg.range_max), 0.0, 1.0)


# --------------------------------------------------------------------------- goal and path


def goal_features(goals: np.ndarray, poses: np.ndarray, cfg: ObservationConfig) -> np.ndarray:
    """o_g: goals (B, 2) in the world -> (B, 3) local polar features."""
    r, th = to_local_polar(goals, poses)
    return _polar_features(r, th, cfg.goal_distance_clip, cfg.range_max)


def velocity_features(velocities: np.ndarray, cfg: ObservationConfig) -> np.ndarray:
    """o_v: (v, w) (B, 2) -> (v / v_max, w / w_max)."""
    vel = np.asarray(velocities, dtype=np.float64)
    return (vel / np.array([cfg.v_max, cfg.w_max])).astype(np.float32)


@dataclass(frozen=True)
class RunningTarget:
    """The running target of each robot on its global path."""

    index: np.ndarray       # (B,) path index: argmin_i |GP[i] - p| + H, clamped to the end
    point: np.ndarray       # (B, 2) GP[index] (world); training's progress reward uses it
    direction: np.ndarray   # (B,) world heading of the path at the target (rad)
    nearest: np.ndarray     # (B,) the argmin itself (PathProgress keeps it as the next lower)


def running_target(paths: np.ndarray, poses: np.ndarray, horizon: int,
                   lengths: np.ndarray | None = None, lower: np.ndarray | None = None,
                   window: int = 0) -> RunningTarget:
    """``p_target = GP[argmin_i |GP[i] - p_agent| + H]`` (paper, eq. 3), H clamped to the end.

    ``paths`` (B, P, 2) padded paths with ``lengths`` (B,) valid points each (all P when None),
    or one path (P, 2) with one pose (3,). Ties pick the earliest point. The direction is
    that of the segment leaving the target (entering it at the path's end); a one-point path
    points from the robot to the target, or along the heading when the robot is on it.
    Raises ValueError for an empty path: no path means no target (the robot must stop).

    ``lower`` (B,) and ``window`` > 0 restrict the argmin of row b to the indices
    ``lower[b] .. lower[b] + window`` (a row with ``lower[b] < 0`` searches the whole path):
    the progress-windowed form that ``PathProgress`` drives. Eq. 3 over the whole path picks
    the Euclidean-nearest point even through a wall: a robot beside the wall of the doorway
    under its goal is nearer to the path's last leg, beyond the wall, than to the leg that
    leads to the door, and its target then lies behind the wall.
    """
    paths = np.asarray(paths, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    if paths.ndim == 2:
        paths, poses = paths[None], poses.reshape(1, 3)
    if paths.ndim != 3 or paths.shape[-1] != 2 or poses.shape != (len(paths), 3):
        raise ValueError(f"paths must be (B, P, 2) with poses (B, 3), got {paths.shape} and "
                         f"{poses.shape}")
    b, p = paths.shape[:2]
    rows = np.arange(b)
    d2 = np.square(paths[..., 0] - poses[:, 0:1]) + np.square(paths[..., 1] - poses[:, 1:2])
    if lengths is None:
        if p == 0:
            raise ValueError("every path needs at least one point (empty path: no target)")
        last = np.full(b, p - 1)
    else:
        lengths = np.asarray(lengths, dtype=np.int64)
        if lengths.min() < 1 or lengths.max() > p:
            raise ValueError(f"every path needs 1..{p} points, got lengths {lengths.tolist()}")
        last = lengths - 1
        if lengths.min() < p:
            d2[np.arange(p) > last[:, None]] = np.inf
    if lower is not None and window > 0:
        lo = np.asarray(lower, dtype=np.int64).reshape(b)
        idx = np.arange(p)[None]
        bounded = lo[:, None] >= 0
        outside = bounded & ((idx < lo[:, None]) | (idx > lo[:, None] + window))
        outside &= ~np.all(outside | ~np.isfinite(d2), axis=1, keepdims=True)  # a stale lower
        d2 = np.where(outside, np.inf, d2)          # past a shortened path: search it all
    nearest = np.argmin(d2, axis=1)
    k = np.minimum(nearest + horizon, last)
    point = paths[rows, k]
    seg = np.where((k < last)[:, None], paths[rows, np.minimum(k + 1, last)] - point,
                   point - paths[rows, np.maximum(k - 1, 0)])
    degenerate = np.abs(seg).sum(axis=1) <= 1e-12
    if degenerate.any():   # one-point path or repeated points: toward the target, else heading
        toward = point - poses[:, :2]
        seg = np.where(degenerate[:, None], toward, seg)
        still = np.abs(seg).sum(axis=1) <= 1e-12
        seg[still] = np.stack([np.cos(poses[still, 2]), np.sin(poses[still, 2])], -1)
    return RunningTarget(k, point, np.arctan2(seg[:, 1], seg[:, 0]), nearest)


class PathProgress:
    """Each robot's progress along its global path: the index of its nearest path point.

    Why: eq. 3 of the paper searches the whole path for the nearest point, so a robot that
    the crowd pushed against a wall can "jump" to a later stretch of its path on the far side
    of the wall and be sent into it (measured in doorway_eval: 18 of 45 robots still driving
    at the time limit had their target behind the wall). Searching only ``window`` points
    ahead of the last nearest point follows the path the way a path tracker does; ``window``
    0 is the paper's memoryless rule. A new path must be announced with ``reset`` (its first
    target is then searched on the whole path again).
    """

    def __init__(self, n: int, window: int) -> None:
        if window < 0:
            raise ConfigError(f"episode.path_window must be >= 0 (0 = whole path), got {window}")
        self.window = int(window)
        self.lower = np.full(n, -1, dtype=np.int64)

    def reset(self, rows: np.ndarray | slice | int | None = None) -> None:
        """Forget the progress of ``rows`` (all when None): they got new paths."""
        self.lower[slice(None) if rows is None else rows] = -1

    def target(self, paths: np.ndarray, poses: np.ndarray, horizon: int,
               lengths: np.ndarray | None = None, rows: np.ndarray | None = None,
               advance: bool = True) -> RunningTarget:
        """``running_target`` of ``rows`` (all robots when None), searched from their progress;
        with ``advance`` their progress moves to the nearest points found."""
        sel = np.arange(len(self.lower)) if rows is None else np.asarray(rows, dtype=np.int64)
        t = running_target(paths, poses, horizon, lengths, self.lower[sel], self.window)
        if advance and self.window > 0:
            self.lower[sel] = t.nearest
        return t


class PaddedPaths(NamedTuple):
    """N paths of different lengths as one array, for one batched ``running_target`` call."""

    points: np.ndarray     # (N, P, 2), each path padded with its last point
    lengths: np.ndarray    # (N,) valid points, at least 1 (an empty path reads as one point)
    has: np.ndarray        # (N,) bool: the path is not empty


def padded_paths(paths: Sequence[np.ndarray]) -> PaddedPaths:
    """``paths`` (N arrays (K_i, 2), K_i may be 0) padded for ``running_targets``; a caller
    that keeps its paths over many steps pads them once per change."""
    lengths = np.array([len(p) for p in paths], dtype=np.int64)
    out = np.zeros((len(paths), max(1, int(lengths.max(initial=0))), 2))
    for i, p in enumerate(paths):
        if len(p):
            out[i, :len(p)] = p
            out[i, len(p):] = p[-1]
    return PaddedPaths(out, np.maximum(lengths, 1), lengths > 0)


def running_targets(paths: Sequence[np.ndarray] | PaddedPaths, poses: np.ndarray,
                    horizon: int, progress: PathProgress | None = None) -> np.ndarray:
    """(N, 2) running target (``running_target``'s point) of every robot on its path; NaN
    for an empty path (no path, no target: the robot must stop).

    ``paths``: N arrays (K_i, 2) or their ``padded_paths``; ``poses`` (N, 3) or positions
    (N, 2). With ``progress`` the search starts from (and advances) each robot's progress,
    as ``LocalNavigator`` does.
    """
    padded = paths if isinstance(paths, PaddedPaths) else padded_paths(paths)
    points, lengths, has = padded
    poses = np.asarray(poses, dtype=np.float64).reshape(len(points), -1)
    if poses.shape[1] == 2:                # the heading only orients a target's direction
        poses = np.column_stack([poses, np.zeros(len(poses))])
    targets = np.full((len(points), 2), np.nan)
    if has.any():
        if progress is None:
            t = running_target(points[has], poses[has], horizon, lengths[has])
        else:
            t = progress.target(points[has], poses[has], horizon, lengths[has],
                                rows=np.flatnonzero(has))
        targets[has] = t.point
    return targets


def path_features(target: RunningTarget, poses: np.ndarray, cfg: ObservationConfig) -> np.ndarray:
    """o_gp: (B, 5) running target in local polar features + path direction at the target."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    r, th = to_local_polar(target.point, poses)
    phi = target.direction - poses[:, 2]
    feats = _polar_features(r, th, cfg.goal_distance_clip, cfg.range_max, PATH_FEATURES)
    feats[:, 3] = np.cos(phi)
    feats[:, 4] = np.sin(phi)
    return feats


# --------------------------------------------------------------------------- neighbours


@dataclass(frozen=True)
class NeighbourGraph:
    """o_C: nodes (B, K, 5) nearest first, padded rows zero; mask (B, K) 1 = real node."""

    nodes: np.ndarray
    mask: np.ndarray
    counts: np.ndarray = field(repr=False)   # (B,) real nodes per robot


def neighbour_graph(points: np.ndarray, velocities: np.ndarray, poses: np.ndarray,
                    cfg: ObservationConfig, valid: np.ndarray | None = None,
                    pad_to: int | None = None) -> NeighbourGraph:
    """Build o_C from neighbours' closest points and velocities, both in the world frame.

    ``points``/``velocities`` (B, K, 2), ``valid`` (B, K) (all when None). Neighbours beyond
    the LiDAR range are dropped, the nearest ``min(pad_to, max_neighbours)`` are kept and the
    graph is padded to ``pad_to`` nodes (``cfg.max_neighbours`` when None: a fixed shape for
    training). K = 0 (nobody around) gives an all-padding graph; the network's masked
    attention makes its output independent of how much padding there is.
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    b = len(poses)
    points = np.asarray(points, dtype=np.float64).reshape(b, -1, 2)
    velocities = np.asarray(velocities, dtype=np.float64).reshape(b, -1, 2)
    k_in = points.shape[1]
    m = cfg.max_neighbours if pad_to is None else int(pad_to)
    if m < 0:
        raise ValueError(f"pad_to must be >= 0, got {pad_to}")
    nodes = np.zeros((b, m, NODE_FEATURES), dtype=np.float32)
    mask = np.zeros((b, m), dtype=np.float32)
    take = min(m, k_in, cfg.max_neighbours)
    if take == 0:
        return NeighbourGraph(nodes, mask, np.zeros(b, dtype=np.int64))
    dx = points[..., 0] - poses[:, 0:1]
    dy = points[..., 1] - poses[:, 1:2]
    r = np.hypot(dx, dy)
    keep = (r <= cfg.neighbour_range) & np.isfinite(velocities).all(axis=-1)  # NaN -> False
    if valid is not None:
        keep &= np.asarray(valid, dtype=bool).reshape(b, k_in)
    order = np.argsort(np.where(keep, r, np.inf), axis=1, kind="stable")[:, :take]
    rows = np.arange(b)[:, None]
    sel = keep[rows, order]
    yaw = poses[:, 2:3]
    th = np.arctan2(dy[rows, order], dx[rows, order]) - yaw
    vx, vy = velocities[rows, order, 0], velocities[rows, order, 1]
    c, s = np.cos(yaw), np.sin(yaw)
    feats = _polar_features(r[rows, order], th, np.inf, cfg.range_max, NODE_FEATURES)
    feats[..., 3] = (c * vx + s * vy) / cfg.v_max
    feats[..., 4] = (c * vy - s * vx) / cfg.v_max
    nodes[:, :take] = np.where(sel[..., None], feats, np.float32(0.0))
    mask[:, :take] = sel
    return NeighbourGraph(nodes, mask, sel.sum(axis=1))


def runtime_pad(counts: Iterable[int], cfg: ObservationConfig) -> int:
    """Node count for a batch at run time: the largest kept count, at least 1."""
    counts = list(counts)
    return max(1, min(max(counts, default=0), cfg.max_neighbours))


def disc_neighbours(positions: np.ndarray, velocities: np.ndarray, radius: float,
                    present: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground-truth neighbours: every other robot of the same world as a disc (training, the
    evaluation's ``truth`` source, the benchmarks, ``policy_api.perceived_neighbours``).

    ``positions``/``velocities`` (W, N, 2) world frame, ``present`` (W, N) robots that are
    still in the world. Returns the closest point of each other robot's disc to each robot,
    its velocity and validity: (W, N, N-1, 2), (W, N, N-1, 2), (W, N, N-1) -- the same
    quantities the tracker reports (closest point of the cluster, track velocity).
    """
    pos = np.asarray(positions, dtype=np.float64)
    vel = np.asarray(velocities, dtype=np.float64)
    w, n = pos.shape[:2]
    others = other_indices(n)
    closest = disc_closest_points(pos[:, others], pos[:, :, None, :], radius)  # (W, N, N-1, 2)
    present = np.ones((w, n), bool) if present is None else np.asarray(present, bool)
    return closest, vel[:, others], present[:, others]


def other_indices(n: int) -> np.ndarray:
    """(n, n-1): row i lists every robot but i, in order."""
    return np.array([[j for j in range(n) if j != i] for i in range(n)],
                    dtype=np.int64).reshape(n, max(n - 1, 0))


def disc_closest_points(centres: np.ndarray, observers: np.ndarray,
                        radius: float) -> np.ndarray:
    """The point of each disc of ``radius`` around ``centres`` closest to its observer
    (arrays (..., 2) that broadcast): what a LiDAR tracker reports of a round body."""
    d = observers - centres
    dist = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-9)
    return centres + radius * d / dist[..., None]


# --------------------------------------------------------------------------- assembly


def build_observation(cfg: ObservationConfig, variant: str, frames: np.ndarray,
                      poses: np.ndarray, velocities: np.ndarray, goals: np.ndarray,
                      target: RunningTarget | None = None,
                      graph: NeighbourGraph | None = None) -> dict[str, np.ndarray]:
    """The model inputs of ``variant`` for B robots, keyed by input name (see module doc).

    ``frames`` (B, F, beams) metres (``ScanHistory.frames``), ``poses`` (B, 3),
    ``velocities`` (B, 2) own (v, w), ``goals`` (B, 2); ``target`` is needed unless the
    variant is ``no_gp``, ``graph`` unless it is ``no_gnn``.
    """
    names = input_names(variant)
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    obs = {"scans": scan_features(frames, cfg), "goal": goal_features(goals, poses, cfg),
           "velocity": velocity_features(velocities, cfg)}
    if "path" in names:
        if target is None:
            raise ValueError(f"variant {variant!r} needs the running target (o_gp)")
        obs["path"] = path_features(target, poses, cfg)
    if "nodes" in names:
        if graph is None:
            raise ValueError(f"variant {variant!r} needs the neighbour graph (o_C)")
        obs["nodes"], obs["mask"] = graph.nodes, graph.mask
    return obs


def action_to_command(actions: np.ndarray, cfg: ObservationConfig) -> np.ndarray:
    """Normalised actions (B, 2) -> (v, w) in m/s and rad/s, clipped to the robot limits."""
    a = np.clip(np.asarray(actions, dtype=np.float64), _ACTION_LO, _ACTION_HI)
    return a * np.array([cfg.v_max, cfg.w_max])


_ACTION_LO, _ACTION_HI = np.array([0.0, -1.0]), np.array([1.0, 1.0])


__all__ = [
    "LAYOUT_VERSION", "OUTPUT_NAME", "NeighbourGraph", "ObservationConfig", "PaddedPaths",
    "PathProgress", "RunningTarget", "ScanHistory", "ScanResampler", "action_to_command",
    "build_observation", "disc_closest_points", "disc_neighbours", "goal_features",
    "input_names", "neighbour_graph", "other_indices", "padded_paths", "path_features",
    "running_target", "running_targets", "runtime_pad", "scan_features", "to_local_polar",
    "velocity_features", "world_to_robot", "wrap_angle",
]

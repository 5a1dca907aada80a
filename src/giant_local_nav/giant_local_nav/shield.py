"""A LiDAR collision shield: the last line between the learned policy and the motors.

Why: a robot that touches anything is out of the episode (and, on a real base, has hit
something). The policy drives well but not perfectly: in the evaluation doorway, crowded
robots entering the 0.8 m door at an angle graze its jambs, stay there collided and block the
door for everyone behind them. Nav2 users expect a collision monitor between the controller
and the base for exactly this; this is the same idea on the scan the policy already sees.

The rule, per robot and control step: sweep the commanded unicycle motion (v, w) over
``horizon_s`` and measure the clearance from the robot's centre to every LiDAR return (in the
robot frame, so odometry noise does not enter). If the sweep would come closer than
``radius + margin`` to a return, the forward speed is scaled down to the largest of
``speed_scales`` whose sweep keeps that clearance; the turn rate is left as it is, since a
disc turning on the spot cannot hit anything. A robot already inside the margin may still
move, but never closer than it is. Scale 0 (turn on the spot) is always allowed, so the
shield can only slow a robot, never push it.

The obstacle points are the scan's returns and, because 120 beams are 3 degrees apart and a
wall's end is rarely hit by one, where each wall may run on past its last return
(``edge_extension``, ``edge_points``) and the previous scan's points moved by odometry
(``previous_scan``); both were measured on door jambs that the returns alone missed.

Plain numpy, no rclpy: ``controller.LocalNavigator`` applies it, so the node and the
in-process evaluation behave the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from giant_common.kinematics import integrate


@dataclass(frozen=True)
class CollisionShield:
    """Forward-speed limiter from the latest scan (see the module docstring)."""

    radius: float                 # m, robot.radius
    margin: float                 # m kept between the body and any return
    horizon_s: float              # s of commanded motion that must be free
    samples: int = 4              # points checked along the sweep
    previous_scan: bool = False   # also check the previous scan's returns (``limit``)
    edge_extension: float = 0.0   # m a surface may run on past its last return (``edges``)
    edge_gap: float = 0.6         # m; two returns closer than this are one surface
    speed_scales: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25, 0.0)

    def __post_init__(self) -> None:
        if not self.radius > 0.0:
            raise ValueError(f"shield radius must be > 0 (m), got {self.radius}")
        if not self.margin >= 0.0:
            raise ValueError(f"shield margin must be >= 0 (m), got {self.margin}")
        if not self.horizon_s > 0.0:
            raise ValueError(f"shield horizon must be > 0 (s), got {self.horizon_s}")
        if self.samples < 1:
            raise ValueError(f"shield samples must be >= 1, got {self.samples}")
        if not self.edge_extension >= 0.0:
            raise ValueError(f"shield edge extension must be >= 0 (m), got "
                             f"{self.edge_extension}")
        s = self.speed_scales
        if not s or s[-1] != 0.0 or any(b >= a for a, b in zip(s[:-1], s[1:], strict=True)):
            raise ValueError(f"speed_scales must be decreasing and end with 0, got {s}")

    def sweep(self, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Positions (B, S, K, 2) in the start frame: every speed scale, K times up to the
        horizon, for commands v (B,), w (B,) (exact unicycle arcs)."""
        tau = self.horizon_s * np.arange(1, self.samples + 1) / self.samples     # (K,)
        vs = v[:, None] * np.asarray(self.speed_scales)[None, :]                  # (B, S)
        wt = w[:, None, None] * tau[None, None, :]                                # (B, 1, K)
        straight = np.abs(w) < 1e-9
        w_safe = np.where(straight, 1.0, w)[:, None, None]
        x = np.where(straight[:, None, None], tau[None, None, :],
                     np.sin(wt) / w_safe) * vs[:, :, None]
        y = np.where(straight[:, None, None], 0.0, (1.0 - np.cos(wt)) / w_safe) * vs[:, :, None]
        return np.stack([x, y], axis=-1)

    def limit(self, cmds: np.ndarray, ranges: np.ndarray, angles: np.ndarray,
              range_max: float, previous: tuple[np.ndarray, np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """Commands (B, 2) with v scaled where needed, and which rows were limited.

        ``ranges`` (B, beams) metres at beam ``angles`` (beams,) relative to the heading;
        readings at or beyond ``range_max`` are no return (nothing there). ``previous``:
        the scan before it (B, beams) and the motion since (B, 3: dx, dy, dyaw in that scan's
        frame); its obstacle points, moved into the current frame, are checked too. Why: 120
        beams are 3 degrees apart, and a door jamb seen at a grazing angle can fall between
        two beams of one scan (doorway: the nearest return on the wall 0.15 m past the jamb);
        from the robot's pose a control period earlier the jamb is at another bearing.
        """
        cmds = np.asarray(cmds, dtype=np.float64).reshape(-1, 2)
        out, slowed = cmds.copy(), np.zeros(len(cmds), dtype=bool)
        if not len(cmds):
            return out, slowed
        reach = self.reach(cmds[:, 0])                  # only points nearer than this count
        scans = np.asarray(ranges).reshape(len(cmds), -1)
        if previous is None:
            b, pts = self.obstacles(scans, angles, range_max, within=reach)
        else:   # both scans in one call (rows B.. are the previous scan's)
            motion = np.asarray(previous[1], dtype=np.float64).reshape(-1, 3)
            # a point moves by at most the motion's length into the current frame
            lag = np.hypot(motion[:, 0], motion[:, 1])
            b, pts = self.obstacles(
                np.concatenate([scans, np.asarray(previous[0]).reshape(scans.shape)]), angles,
                range_max, within=np.concatenate([reach, reach + lag]))
            old = b >= len(cmds)
            if old.any():
                b[old] -= len(cmds)
                pts[old] = to_current_frame(pts[old], motion[b[old]])
        dist = np.hypot(pts[:, 0], pts[:, 1])
        near = dist < reach[b]
        if not near.any():
            return out, slowed
        order = np.argsort(b[near], kind="stable")
        b, pts, dist = b[near][order], pts[near][order], dist[near][order]
        rows, starts = np.unique(b, return_index=True)                           # (R,)
        need = np.minimum(self.radius + self.margin, np.minimum.reduceat(dist, starts))
        pos = self.sweep(out[rows, 0], out[rows, 1])                             # (R, S, K, 2)
        at = np.searchsorted(rows, b)                                            # (M,)
        swept = pos[at]                                                          # (M, S, K, 2)
        dx, dy = swept[..., 0] - pts[:, 0, None, None], swept[..., 1] - pts[:, 1, None, None]
        d = np.sqrt((dx * dx + dy * dy).min(axis=2))                             # (M, S)
        clear = np.minimum.reduceat(d, starts, axis=0)                           # (R, S)
        ok = clear >= need[:, None] - 1e-9
        ok[:, -1] = True                                                         # v = 0
        scale = np.asarray(self.speed_scales)[np.argmax(ok, axis=1)]
        out[rows, 0] *= scale
        slowed[rows] = scale < 1.0
        return out, slowed

    def reach(self, v: np.ndarray) -> np.ndarray:
        """Distance (B,) within which a point can matter to a robot commanded forward speed
        ``v``: every sweep point lies within ``|v| x horizon`` of the start, and a point
        farther than ``radius + margin`` from all of them never limits it."""
        return self.radius + self.margin + np.abs(v) * self.horizon_s

    def candidates(self, cmds: np.ndarray, ranges: np.ndarray,
                   previous_ranges: np.ndarray | None = None,
                   max_lag: np.ndarray | None = None) -> np.ndarray:
        """Rows (B,) that ``limit`` could change: a reading (current scan, or the previous
        one with its points moved by at most ``max_lag`` (B,) m) near enough to matter.

        Why: most of the time nothing is within a robot's reach (``radius + margin +
        v x horizon``); the caller then skips the exact previous-scan motion and the sweep
        for that robot. Exact: ``limit`` leaves every other row unchanged, because its own
        prefilter (``obstacles``' ``within``, with the exact lag <= ``max_lag``) keeps no
        point of it.
        """
        cmds = np.asarray(cmds, dtype=np.float64).reshape(-1, 2)
        reach = self.reach(cmds[:, 0]) + self.edge_extension   # an edge point: that far on
        r = np.asarray(ranges).reshape(len(cmds), -1)
        near = (r < reach[:, None]).any(axis=1)           # NaN compares False: no return
        if previous_ranges is not None:
            lag = np.zeros(len(cmds)) if max_lag is None else np.asarray(max_lag, np.float64)
            prev = np.asarray(previous_ranges).reshape(r.shape)
            near |= (prev < (reach + lag)[:, None]).any(axis=1)
        return near

    def obstacles(self, ranges: np.ndarray, angles: np.ndarray, range_max: float,
                  within: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The points one scan (B, beams) says may be occupied, as (row (M,), point (M, 2)):
        its returns and, with ``edge_extension``, where each surface may run on past its
        last return (``edge_points``). ``within`` (B,): only points that may lie closer than
        this to the robot (all when None) -- an extension point lies within
        ``edge_extension`` of its return."""
        r = np.asarray(ranges, dtype=np.float64)
        valid = (r >= 0.0) & (r < range_max)                   # NaN, inf, far: no return
        keep = valid if within is None else valid & (
            r < (np.asarray(within) + self.edge_extension)[:, None])
        b, j = np.nonzero(keep)
        pts = _polar(r[b, j], angles[j])
        if self.edge_extension > 0.0 and len(b):
            b_e, p_e = edge_points(r, valid, angles, b, j, pts, self.edge_gap,
                                   self.edge_extension)
            b, pts = np.concatenate([b, b_e]), np.concatenate([pts, p_e])
        return b, pts


def _polar(r: np.ndarray, a: np.ndarray) -> np.ndarray:
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def edge_points(r: np.ndarray, valid: np.ndarray, angles: np.ndarray, b: np.ndarray,
                j: np.ndarray, pts: np.ndarray, gap: float, extension: float,
                samples: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Where a surface seen by a scan may continue, unseen, past its last return.

    Why: a wall's end (a door jamb) is almost never hit by a beam. The last beam on the wall
    hits it some way before the end; the next beam passes beyond the end. For a straight
    surface, the end lies between the last return and the point where the surface's line,
    through the last two returns, crosses the next beam (had the wall reached that point,
    the next beam would have hit it). That segment, at most ``extension`` long, is sampled
    with ``samples`` points. A return (row ``b``, beam ``j``, point ``pts`` of the scan
    ``r`` (B, beams) with returns ``valid``) is an edge toward a neighbouring beam that has
    no return or one farther by more than ``gap``, and needs a return on its other side
    within ``gap`` (one surface). Returns (row (E,), point (E, 2)).
    """
    n = r.shape[1]
    # both directions at once: toward the next beam (+1) and toward the previous one (-1)
    b2, j2, p2 = np.tile(b, 2), np.tile(j, 2), np.tile(pts, (2, 1))
    step = np.repeat([1, -1], len(b))
    jp, jn = (j2 - step) % n, (j2 + step) % n
    rj, rn = r[b2, j2], r[b2, jn]
    cand = valid[b2, jp] & (~valid[b2, jn] | (rn > rj + gap))    # range-only tests first
    if not cand.any():
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    b2, p2, jp, jn = b2[cand], p2[cand], jp[cand], jn[cand]
    d = p2 - _polar(r[b2, jp], angles[jp])                       # along the surface
    length = np.hypot(d[:, 0], d[:, 1])
    edge = (length < gap) & (length > 0.0)
    p, u = p2[edge], d[edge] / length[edge, None]
    ray = np.column_stack([np.cos(angles[jn[edge]]), np.sin(angles[jn[edge]])])
    # p + t u = s * ray  ->  t = cross(ray, p) / cross(u, ray)
    cross_u = u[:, 0] * ray[:, 1] - u[:, 1] * ray[:, 0]
    cross_p = ray[:, 0] * p[:, 1] - ray[:, 1] * p[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross_p / cross_u
    good = t > 0.0                                              # NaN: parallel, none
    t = np.minimum(t[good], extension)
    frac = np.arange(1, samples + 1) / samples
    ext = p[good, None, :] + (t[:, None] * frac)[..., None] * u[good, None, :]
    return np.repeat(b2[edge][good], samples), ext.reshape(-1, 2)


def unicycle_motion(v: np.ndarray, w: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """(B, 3) displacement (dx, dy, dyaw) in the start frame after ``dt`` s at (v, w): the
    simulator's own closed-form arc (``giant_common.kinematics.integrate``) from the origin."""
    v, w, dt = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (v, w, dt)))
    return integrate(np.zeros(v.shape + (3,)), v, w, dt)


def to_current_frame(pts: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """Points (..., 2) of an earlier frame in the frame reached after ``motion`` (..., 3),
    one motion per point."""
    m = np.asarray(motion, dtype=np.float64)
    c, s = np.cos(m[..., 2]), np.sin(m[..., 2])
    x, y = pts[..., 0] - m[..., 0], pts[..., 1] - m[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y], axis=-1)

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

Plain numpy, no rclpy: ``controller.LocalNavigator`` applies it, so the node and the
in-process evaluation behave the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
        frame); its returns, moved into the current frame, are checked too. Why: 120 beams
        are 3 degrees apart, and a door jamb seen at a grazing angle can fall between two
        beams of one scan (doorway: the last beam on the wall hit it 0.28 m past the jamb);
        from the robot's pose a control period earlier the jamb is at another bearing.
        """
        cmds = np.asarray(cmds, dtype=np.float64).reshape(-1, 2)
        out, slowed = cmds.copy(), np.zeros(len(cmds), dtype=bool)
        if not len(cmds):
            return out, slowed
        r = np.asarray(ranges).reshape(len(cmds), -1)
        # Rows with nothing within reach of any sweep point are left as they are, exactly:
        # every obstacle point lies within edge_extension of a return, a previous-scan point
        # within the motion's length of where it was.
        reach = self.radius + self.margin + np.abs(cmds[:, 0]) * self.horizon_s + \
            self.edge_extension
        rows = _nearest(r, range_max) < reach
        if previous is not None:
            old = np.asarray(previous[0]).reshape(len(cmds), -1)
            motion = np.asarray(previous[1], dtype=np.float64).reshape(-1, 3)
            rows |= _nearest(old, range_max) - np.hypot(motion[:, 0], motion[:, 1]) < reach
        rows = np.flatnonzero(rows)
        if not len(rows):
            return out, slowed
        pts = self.obstacles(r[rows], angles, range_max)
        if previous is not None:
            moved = to_current_frame(self.obstacles(old[rows], angles, range_max), motion[rows])
            pts = np.concatenate([pts, moved], axis=1)
        out[rows], slowed[rows] = self.limit_points(cmds[rows], pts)
        return out, slowed

    def obstacles(self, ranges: np.ndarray, angles: np.ndarray, range_max: float) -> np.ndarray:
        """The points (B, P, 2) one scan says may be occupied: its returns and, with
        ``edge_extension``, where each surface may run on past its last return."""
        pts = returns(ranges, angles, range_max)
        if self.edge_extension > 0.0:
            pts = np.concatenate([pts, edges(pts, angles, self.edge_gap,
                                             self.edge_extension)], axis=1)
        return pts

    def limit_points(self, cmds: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``limit`` on obstacle points (B, P, 2) in the robot frame (NaN rows: no point)."""
        out = np.asarray(cmds, dtype=np.float64).reshape(-1, 2).copy()
        slowed = np.zeros(len(out), dtype=bool)
        dist = np.hypot(pts[..., 0], pts[..., 1])          # NaN: no point
        keep = self.radius + self.margin
        # A point farther than keep + the arc length v * horizon cannot be reached by any
        # sweep point (each lies within v * horizon of the start): only the near ones count.
        # NaN compares False: no point.
        reach = keep + np.abs(out[:, 0]) * self.horizon_s
        near = dist < reach[:, None]
        rows = np.flatnonzero(near.any(axis=1))
        if not len(rows):
            return out, slowed
        now = np.where(near[rows], dist[rows], np.inf).min(axis=1)             # (R,)
        need = np.minimum(keep, now)                                             # (R,)
        b, j = np.nonzero(near[rows])                                            # (M,)
        p = pts[rows][b, j].astype(np.float64)                                   # (M, 2)
        pos = self.sweep(out[rows, 0], out[rows, 1])                             # (R, S, K, 2)
        d = np.linalg.norm(pos[b] - p[:, None, None, :], axis=-1).min(axis=2)    # (M, S)
        starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])    # b is sorted: one run a row
        clear = np.minimum.reduceat(d, starts, axis=0)                           # (R, S)
        ok = clear >= need[:, None] - 1e-9
        ok[:, -1] = True                                                         # v = 0
        scale = np.asarray(self.speed_scales)[np.argmax(ok, axis=1)]
        out[rows, 0] *= scale
        slowed[rows] = scale < 1.0
        return out, slowed


def _nearest(ranges: np.ndarray, range_max: float) -> np.ndarray:
    """Per row, the nearest return (inf when none)."""
    r = np.asarray(ranges)
    return np.where((r >= 0.0) & (r < range_max), r, np.inf).min(axis=1)


def returns(ranges: np.ndarray, angles: np.ndarray, range_max: float) -> np.ndarray:
    """Scan returns as points (B, beams, 2) in the sensor frame; NaN where no return
    (NaN, +inf, negative or at/beyond ``range_max``)."""
    r = np.asarray(ranges, dtype=np.float64)
    r = np.where((r >= 0.0) & (r < range_max), r, np.nan)
    return np.stack([r * np.cos(angles), r * np.sin(angles)], axis=-1)


def edges(pts: np.ndarray, angles: np.ndarray, gap: float, extension: float,
          samples: int = 3) -> np.ndarray:
    """Where a surface seen by a scan may continue, unseen, past its last return.

    Why: a wall's end (a door jamb) is almost never hit by a beam. The last beam on the wall
    hits it some way before the end; the next beam passes beyond the end. For a straight
    surface, the end lies between the last return and the point where the surface's line,
    through the last two returns, crosses the next beam (had the wall reached that point,
    the next beam would have hit it). That segment, at most ``extension`` long, is sampled
    with ``samples`` points. Returns (B, 2 * beams * samples, 2), NaN where no edge: a
    return is an edge toward a neighbouring beam that has no return or one farther away by
    more than ``gap``, and needs a neighbour on the other side within ``gap`` (one surface).
    """
    out = []
    for step in (1, -1):                      # edges toward the next and the previous beam
        prev, nxt = np.roll(pts, step, axis=1), np.roll(pts, -step, axis=1)
        ray = np.stack([np.cos(np.roll(angles, -step)), np.sin(np.roll(angles, -step))], -1)
        d = pts - prev                                              # along the surface
        length = np.hypot(d[..., 0], d[..., 1])
        r = np.hypot(pts[..., 0], pts[..., 1])
        r_next = np.hypot(nxt[..., 0], nxt[..., 1])
        beyond = ~(r_next <= r + gap)                               # NaN (no return): True
        edge = (length < gap) & (length > 0.0) & beyond
        u = d / np.where(length > 0.0, length, 1.0)[..., None]
        # p + t u = s * ray  ->  t = cross(ray, p) / cross(u, ray)
        cross_u = u[..., 0] * ray[..., 1] - u[..., 1] * ray[..., 0]
        cross_p = ray[..., 0] * pts[..., 1] - ray[..., 1] * pts[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = cross_p / cross_u
        t = np.where(edge & (t > 0.0), np.minimum(t, extension), np.nan)
        frac = np.arange(1, samples + 1) / samples
        ext = pts[..., None, :] + (t[..., None] * frac)[..., None] * u[..., None, :]
        out.append(ext.reshape(len(pts), -1, 2))
    return np.concatenate(out, axis=1)


def unicycle_motion(v: np.ndarray, w: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """(B, 3) displacement (dx, dy, dyaw) in the start frame after ``dt`` s at (v, w)."""
    v, w, dt = (np.asarray(a, dtype=np.float64) for a in (v, w, dt))
    th = w * dt
    straight = np.abs(th) < 1e-9
    w_safe = np.where(straight, 1.0, w)
    dx = np.where(straight, v * dt, v * np.sin(th) / w_safe)
    dy = np.where(straight, 0.0, v * (1.0 - np.cos(th)) / w_safe)
    return np.stack(np.broadcast_arrays(dx, dy, th), axis=-1)


def to_current_frame(pts: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """Points (B, P, 2) of an earlier frame in the frame reached after ``motion`` (B, 3)."""
    m = np.asarray(motion, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(m[:, 2])[:, None], np.sin(m[:, 2])[:, None]
    x, y = pts[..., 0] - m[:, 0, None], pts[..., 1] - m[:, 1, None]
    return np.stack([c * x + s * y, -s * x + c * y], axis=-1)

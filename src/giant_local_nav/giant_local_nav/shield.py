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
              range_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Commands (B, 2) with v scaled where needed, and which rows were limited.

        ``ranges`` (B, beams) metres at beam ``angles`` (beams,) relative to the heading;
        readings at or beyond ``range_max`` are no return (nothing there).
        """
        cmds = np.asarray(cmds, dtype=np.float64).reshape(-1, 2)
        out = cmds.copy()
        slowed = np.zeros(len(cmds), dtype=bool)
        if not len(cmds):
            return out, slowed
        r = np.asarray(ranges).reshape(len(cmds), -1)       # float32 from the history is fine
        keep = self.radius + self.margin
        # A return farther than keep + the arc length v * horizon cannot be reached by any
        # sweep point (each lies within v * horizon of the start): only the near ones count.
        # NaN and +inf compare False: no return.
        reach = np.minimum(keep + np.abs(out[:, 0]) * self.horizon_s, range_max)
        near = (r < reach[:, None]) & (r >= 0.0)
        rows = np.flatnonzero(near.any(axis=1))
        if not len(rows):
            return out, slowed
        rr = r[rows].astype(np.float64)                                         # (R, n)
        now = np.where((rr < range_max) & (rr >= 0.0), rr, np.inf).min(axis=1)  # (R,)
        need = np.minimum(keep, now)                                             # (R,)
        b, j = np.nonzero(near[rows])                                            # (M,)
        pts = np.column_stack([rr[b, j] * np.cos(angles[j]),
                               rr[b, j] * np.sin(angles[j])])                    # (M, 2)
        pos = self.sweep(out[rows, 0], out[rows, 1])                             # (R, S, K, 2)
        d = np.linalg.norm(pos[b] - pts[:, None, None, :], axis=-1).min(axis=2)  # (M, S)
        starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])    # b is sorted: one run a row
        clear = np.minimum.reduceat(d, starts, axis=0)                           # (R, S)
        ok = clear >= need[:, None] - 1e-9
        ok[:, -1] = True                                                         # v = 0
        scale = np.asarray(self.speed_scales)[np.argmax(ok, axis=1)]
        out[rows, 0] *= scale
        slowed[rows] = scale < 1.0
        return out, slowed

"""Pictures of episodes: a PNG (map, trajectories, robots, goals) and an animated GIF.

Pillow only (no matplotlib at run time), so the simulator can draw on a headless robot
computer. Files are written atomically (temporary file + rename): an interrupted run never
leaves a half-written picture behind.
"""

from __future__ import annotations

import colorsys
import os
import tempfile
from pathlib import Path

import numpy as np
from giant_common.geometry import StaticGeometry
from PIL import Image, ImageDraw

BACKGROUND = (255, 255, 255)
WALL = (40, 40, 40)
OBSTACLE = (150, 150, 150)
COLLIDED_COLOUR = (220, 0, 0)


def palette(n: int) -> list[tuple[int, int, int]]:
    """``n`` distinguishable colours."""
    return [tuple(int(255 * c) for c in colorsys.hsv_to_rgb((i * 0.618) % 1.0, 0.75, 0.85))
            for i in range(n)]


class Canvas:
    """World-to-pixel transform over a geometry's bounds (y up in the world, down in images)."""

    def __init__(self, geom: StaticGeometry, px_per_m: float, extra: np.ndarray | None = None):
        xmin, ymin, xmax, ymax = geom.bounds
        if extra is not None and len(extra):
            xmin, ymin = min(xmin, extra[:, 0].min()), min(ymin, extra[:, 1].min())
            xmax, ymax = max(xmax, extra[:, 0].max()), max(ymax, extra[:, 1].max())
        m = 0.5
        self.x0, self.y1 = xmin - m, ymax + m
        self.s = px_per_m
        self.size = (int((xmax - xmin + 2 * m) * px_per_m), int((ymax - ymin + 2 * m) * px_per_m))
        self.geom = geom

    def px(self, xy: np.ndarray) -> list[tuple[float, float]]:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return [((x - self.x0) * self.s, (self.y1 - y) * self.s) for x, y in xy]

    def base(self) -> Image.Image:
        im = Image.new("RGB", self.size, BACKGROUND)
        d = ImageDraw.Draw(im)
        for poly in self.geom.polygons:
            d.polygon(self.px(poly), fill=OBSTACLE)
        for x, y, r in self.geom.discs:
            (a, b), = self.px([[x - r, y + r]])
            (c, e), = self.px([[x + r, y - r]])
            d.ellipse([a, b, c, e], fill=OBSTACLE)
        for seg in self.geom.segments:
            d.line(self.px(seg.reshape(2, 2)), fill=WALL, width=max(2, int(self.s * 0.05)))
        return im

    def robots(self, d: ImageDraw.ImageDraw, poses: np.ndarray, radius: float,
               colours: list, status: np.ndarray | None = None) -> None:
        r = radius * self.s
        for i, (x, y, th) in enumerate(poses):
            (cx, cy), = self.px([[x, y]])
            outline = COLLIDED_COLOUR if status is not None and status[i] == 2 else (0, 0, 0)
            d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colours[i], outline=outline,
                      width=max(1, int(r / 4)))
            d.line([(cx, cy), (cx + r * np.cos(th), cy - r * np.sin(th))], fill=(0, 0, 0),
                   width=max(1, int(r / 5)))

    def goals(self, d: ImageDraw.ImageDraw, goals: np.ndarray, colours: list) -> None:
        g = 0.15 * self.s
        for i, (cx, cy) in enumerate(self.px(goals)):
            d.line([(cx - g, cy - g), (cx + g, cy + g)], fill=colours[i], width=3)
            d.line([(cx - g, cy + g), (cx + g, cy - g)], fill=colours[i], width=3)


def _atomic_save(im: Image.Image, path: Path, **kw: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        im.save(tmp, **kw)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def render_png(path: str | Path, geom: StaticGeometry, trajectory: np.ndarray,
               goals: np.ndarray, radius: float, status: np.ndarray | None = None,
               px_per_m: float = 40.0, paths: list[np.ndarray] | None = None) -> Path:
    """Draw a whole episode: trajectories (T, N, 3), final robots, goals, optional paths."""
    traj = np.asarray(trajectory, dtype=float)
    cv = Canvas(geom, px_per_m, np.vstack([traj[..., :2].reshape(-1, 2), goals]))
    cols = palette(traj.shape[1])
    im = cv.base()
    d = ImageDraw.Draw(im)
    for i, p in enumerate(paths or []):
        if len(p) > 1:
            d.line(cv.px(p), fill=tuple(int(0.5 * c + 127) for c in cols[i]), width=1)
    for i in range(traj.shape[1]):
        d.line(cv.px(traj[:, i, :2]), fill=cols[i], width=2)
    cv.goals(d, goals, cols)
    cv.robots(d, traj[-1], radius, cols, status)
    out = Path(path)
    _atomic_save(im, out)
    return out


def render_gif(path: str | Path, geom: StaticGeometry, trajectory: np.ndarray,
               goals: np.ndarray, radius: float, statuses: np.ndarray | None = None,
               px_per_m: float = 25.0, every: int = 2, dt: float = 0.1,
               max_frames: int = 300) -> Path:
    """Animate an episode (T, N, 3); one frame every ``every`` steps, at most ``max_frames``."""
    traj = np.asarray(trajectory, dtype=float)
    every = max(every, int(np.ceil(len(traj) / max_frames)))
    cv = Canvas(geom, px_per_m, np.vstack([traj[..., :2].reshape(-1, 2), goals]))
    cols = palette(traj.shape[1])
    base = cv.base()
    frames = []
    for t in range(0, len(traj), every):
        im = base.copy()
        d = ImageDraw.Draw(im)
        lo = max(0, t - 20)
        for i in range(traj.shape[1]):
            if t - lo >= 1:
                d.line(cv.px(traj[lo:t + 1, i, :2]), fill=cols[i], width=1)
        cv.goals(d, goals, cols)
        cv.robots(d, traj[t], radius, cols, None if statuses is None else statuses[t])
        frames.append(im.convert("P", palette=Image.Palette.ADAPTIVE, colors=64))
    out = Path(path)
    _atomic_save(frames[0], out, save_all=True, append_images=frames[1:],
                 duration=int(1000 * dt * every), loop=0)
    return out

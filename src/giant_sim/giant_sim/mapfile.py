"""Loading map_server maps (YAML + PGM/PNG), as written by nav2 map_saver or slam_toolbox.

The image is decoded exactly as nav2's ``map_io.cpp`` (``loadMapFromFile``, the Jazzy,
Kilted and Rolling loader) does, so that ``/map`` and the simulated world are the map a nav2
user gets from map_server:

- the image is reduced to one grey level per pixel (GraphicsMagick's grayscale conversion:
  grey images as they are, colour ones by Rec.601 luma) and, for ``trinary`` and ``scale``,
  ``p = 1 - grey / 255`` (``p = grey / 255`` with ``negate``), in float32 as nav2 computes it;
- ``p >= occupied_thresh`` is occupied (100), ``p <= free_thresh`` free (0), else unknown
  (-1); ``scale`` maps the values in between linearly onto ``round(100 (p - free) / (occ -
  free))``; pixels of an image with an alpha channel that are not fully opaque are unknown;
- ``raw`` takes the grey level itself as the occupancy: 0..100 as they are, 101..255 unknown
  (map_saver writes unknown as 255 in raw mode); ``negate`` and alpha do not apply.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from giant_common.atomic import write_bytes, write_text

from giant_common.config import ConfigError, load_yaml
from giant_sim.occupancy import FREE, OCCUPIED, UNKNOWN, GridMap

REQUIRED = ("image", "resolution", "origin")
MODES = ("trinary", "scale", "raw")


def decode_pixels(grey: np.ndarray, alpha: np.ndarray | None, mode: str, negate: bool,
                  occupied_thresh: float, free_thresh: float) -> np.ndarray:
    """Cell values (int8, -1 / 0..100) of 8-bit grey levels, as nav2's map_io computes them.

    nav2 works in float32 (an Eigen float matrix compared with the thresholds cast to float),
    so a grey level that lands exactly on a threshold in real arithmetic is decided by float32
    rounding here too; the in-between values of ``scale`` round half away from zero
    (``std::round``).
    """
    grey = np.asarray(grey, dtype=np.uint8)
    if mode not in MODES:
        raise ValueError(f"unknown map mode {mode!r}; accepted: {list(MODES)}")
    if mode == "raw":
        return np.where(grey <= OCCUPIED, grey, UNKNOWN).astype(np.int8)
    f32 = np.float32
    p = grey.astype(f32) / f32(255.0)
    if not negate:
        p = f32(1.0) - p
    occ_t, free_t = f32(occupied_thresh), f32(free_thresh)
    out = np.full(grey.shape, UNKNOWN, dtype=np.int8)
    out[p >= occ_t] = OCCUPIED
    out[p <= free_t] = FREE                      # applied last, as nav2 does: free wins
    if mode == "scale":
        mid = (p > free_t) & (p < occ_t)
        scaled = (p[mid] - free_t) / f32(occupied_thresh - free_thresh) * f32(100.0)
        out[mid] = _round_half_away(scaled).astype(np.int8)
    if alpha is not None:
        out[np.asarray(alpha) < 255] = UNKNOWN
    return out


def _round_half_away(x: np.ndarray) -> np.ndarray:
    """``std::round`` (half away from zero) without the float error of ``floor(x + 0.5)``."""
    t = np.trunc(x)
    return t + np.where(np.abs(x - t) >= 0.5, np.sign(x), 0)


def image_grey_alpha(im) -> tuple[np.ndarray, np.ndarray | None]:
    """(grey uint8 (H, W), alpha uint8 (H, W) or None) of a PIL image, as GraphicsMagick
    (nav2's image library, 16 bits per sample) hands them to map_io.

    Colour is reduced by GraphicsMagick's integer Rec.601 luma ``(306 R + 601 G + 117 B) >> 10``
    on 16-bit samples, then truncated to 8 bits; 16-bit grey images are truncated to 8 bits.
    An alpha channel exists for images with one (LA, RGBA, ...) or with a tRNS transparency.
    """
    has_alpha = "A" in im.getbands() or "transparency" in im.info
    if im.mode.startswith("I") and "A" not in im.getbands():
        v16 = np.asarray(im, dtype=np.int64)
        grey = (np.clip(v16, 0, 65535) // 257).astype(np.uint8)
        return grey, None
    if im.mode in ("1", "L", "LA", "La"):
        la = np.asarray(im.convert("LA"), dtype=np.uint8)
        return la[..., 0], (la[..., 1] if has_alpha else None)
    rgba = np.asarray(im.convert("RGBA"), dtype=np.int64)
    q = 257 * rgba[..., :3]                              # 8-bit samples as 16-bit quanta
    intensity = (306 * q[..., 0] + 601 * q[..., 1] + 117 * q[..., 2]) >> 10
    grey = (intensity // 257).astype(np.uint8)
    return grey, (rgba[..., 3].astype(np.uint8) if has_alpha else None)


def _negate_flag(value: object, path: Path) -> bool:
    """nav2 reads ``negate`` as an int, else as a YAML bool."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return value != 0
    raise ConfigError(f"{path}: negate must be 0, 1, true or false, got {value!r}")


def load_map(yaml_path: str | Path) -> GridMap:
    """Read a map_server YAML file and its image into a GridMap (row 0 = bottom)."""
    from PIL import Image, UnidentifiedImageError

    path = Path(yaml_path)
    doc = load_yaml(path)
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: a map YAML must be a mapping with keys {list(REQUIRED)}")
    missing = [k for k in REQUIRED if k not in doc]
    if missing:
        raise ConfigError(f"{path}: missing keys {missing} (required: {list(REQUIRED)})")
    try:
        res = float(doc["resolution"])
        origin = [float(v) for v in doc["origin"]]
        occ_t = float(doc.get("occupied_thresh", 0.65))
        free_t = float(doc.get("free_thresh", 0.196))
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: resolution, origin and thresholds must be numbers: {e}"
                          ) from e
    negate = _negate_flag(doc.get("negate", 0), path)
    mode = str(doc.get("mode", "trinary"))
    if mode not in MODES:
        raise ConfigError(f"{path}: unknown mode '{mode}' (accepted: {list(MODES)})")
    if res <= 0:
        raise ConfigError(f"{path}: resolution must be > 0, got {res}")
    if len(origin) != 3:
        raise ConfigError(f"{path}: origin must be [x, y, yaw], got {origin}")
    if abs(origin[2]) > 1e-9:
        raise ConfigError(f"{path}: origin yaw {origin[2]} is not supported (only 0)")
    if not 0.0 <= free_t < occ_t <= 1.0:
        raise ConfigError(f"{path}: need 0 <= free_thresh < occupied_thresh <= 1")
    image = path.parent / str(doc["image"])
    try:
        with Image.open(image) as im:
            grey, alpha = image_grey_alpha(im)
    except FileNotFoundError as e:
        raise ConfigError(f"{path}: image {image} not found") from e
    except (UnidentifiedImageError, OSError) as e:
        raise ConfigError(f"{path}: image {image} is not a readable PGM/PNG: {e}") from e
    if grey.size == 0:
        raise ConfigError(f"{path}: image {image} is empty")
    data = decode_pixels(grey, alpha, mode, negate, occ_t, free_t)
    # Image row 0 is the top of the map; grid row 0 is the bottom.
    return GridMap(np.ascontiguousarray(data[::-1]), res, (origin[0], origin[1]))


def save_map(gm: GridMap, yaml_path: str | Path) -> None:
    """Write a GridMap as map_server YAML + PGM (trinary), e.g. to hand a scenario to nav2."""
    from PIL import Image

    path = Path(yaml_path)
    pix = np.full(gm.data.shape, 205, dtype=np.uint8)
    pix[gm.data == FREE] = 254
    pix[gm.data == OCCUPIED] = 0
    image = path.with_suffix(".pgm")
    buf = io.BytesIO()
    Image.fromarray(pix[::-1]).save(buf, format="PPM")     # PIL writes greyscale as PGM
    write_bytes(image, buf.getvalue())
    write_text(path,
        f"image: {image.name}\nmode: trinary\nresolution: {gm.resolution}\n"
        f"origin: [{gm.origin[0]}, {gm.origin[1]}, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")

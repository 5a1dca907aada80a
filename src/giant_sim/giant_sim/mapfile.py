"""Loading map_server maps (YAML + PGM/PNG), as written by nav2 map_saver or slam_toolbox.

Follows the map_server conventions: p = (255 - value) / 255 (or value / 255 with
``negate: 1``); occupied if p > occupied_thresh, free if p < free_thresh, unknown otherwise
(``mode: trinary``, the default; ``scale`` and ``raw`` are accepted as in nav2).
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
        negate = int(doc.get("negate", 0))
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: resolution, origin, thresholds and negate must be numbers: {e}"
                          ) from e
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
            pix = np.asarray(im.convert("L"), dtype=float)
    except FileNotFoundError as e:
        raise ConfigError(f"{path}: image {image} not found") from e
    except (UnidentifiedImageError, OSError) as e:
        raise ConfigError(f"{path}: image {image} is not a readable PGM/PNG: {e}") from e
    if pix.size == 0:
        raise ConfigError(f"{path}: image {image} is empty")
    pix = pix[::-1]  # image row 0 is the top of the map; grid row 0 is the bottom
    p = pix / 255.0 if negate else (255.0 - pix) / 255.0
    data = np.full(pix.shape, UNKNOWN, dtype=np.int8)
    if mode == "raw":
        data = np.clip(pix, 0, 100).astype(np.int8)
    else:
        data[p > occ_t] = OCCUPIED
        data[p < free_t] = FREE
        if mode == "scale":
            mid = (p >= free_t) & (p <= occ_t)
            data[mid] = np.round(99 * (p[mid] - free_t) / (occ_t - free_t)).astype(np.int8)
    return GridMap(data, res, (origin[0], origin[1]))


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

"""map_server maps in, occupancy grids out, and exact LiDAR against map cells.

The decoding is checked against ``nav2_cell``, a per-pixel transcription of nav2's
``map_io.cpp`` ``loadMapFromFile`` (Jazzy/Rolling: an Eigen float matrix, the thresholds cast
to float, ``std::round``), written independently of the vectorised loader.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_common.robot import shared_params
from giant_sim.lidar import scan
from giant_sim.mapfile import load_map, save_map
from giant_sim.occupancy import OCCUPIED, UNKNOWN, grid_to_geometry, occupancy_grid, world_grid
from giant_sim.scenarios import load_scenario
from PIL import Image

from giant_common.config import ConfigError

F32 = np.float32


def nav2_cell(v: int, mode: str, negate: bool, occ_t: float, free_t: float,
              alpha: int | None = None) -> int:
    """One pixel as map_io.cpp loadMapFromFile computes it (grey level v, alpha or None)."""
    if mode == "raw":
        c = v - 256 if v > 127 else v                  # gray_matrix.cast<int8_t>()
        return c if 0 <= c <= 100 else -1
    n = F32(v) / F32(255.0)                            # cast<float>() / 255.0f
    if not negate:
        n = F32(1.0) - n
    cell = -1
    if n >= F32(occ_t):
        cell = 100
    if n <= F32(free_t):                               # the free select comes second
        cell = 0
    if mode == "scale" and F32(free_t) < n < F32(occ_t):
        x = (n - F32(free_t)) / F32(occ_t - free_t) * F32(100.0)
        cell = int(math.copysign(math.floor(abs(float(x)) + 0.5), float(x)))  # std::round
    if alpha is not None and alpha < 255:
        cell = -1
    return cell


def write_map(tmp_path, pix, **extra):
    Image.fromarray(pix).save(tmp_path / "map.pgm")
    lines = ["image: map.pgm", "resolution: 0.1", "origin: [-1.0, -2.0, 0.0]"]
    lines += [f"{k}: {v}" for k, v in extra.items()]
    (tmp_path / "map.yaml").write_text("\n".join(lines) + "\n")
    return tmp_path / "map.yaml"


def test_load_map_orientation_and_thresholds(tmp_path):
    pix = np.full((20, 30), 254, dtype=np.uint8)
    pix[0, 0] = 0        # top-left pixel: occupied, must end up in the LAST grid row
    pix[19, 29] = 205    # bottom-right: unknown, grid row 0
    gm = load_map(write_map(tmp_path, pix))
    assert gm.shape == (20, 30) and gm.resolution == 0.1 and gm.origin == (-1.0, -2.0)
    assert gm.data[19, 0] == OCCUPIED and gm.data[0, 29] == UNKNOWN
    assert (gm.data == 0).sum() == 598
    neg = load_map(write_map(tmp_path, pix, negate=1))
    assert neg.data[19, 0] == 0


@pytest.mark.parametrize("content,match", [
    ("resolution: 0.1\norigin: [0, 0, 0]\n", "missing keys.*image"),
    ("image: map.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution must be > 0"),
    ("image: nothere.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", "not found"),
    ("image: map.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n", "unknown mode"),
    ("image: map.pgm\nresolution: [\n", "malformed YAML"),
])
def test_bad_map_files(tmp_path, content, match):
    Image.fromarray(np.zeros((4, 4), dtype=np.uint8)).save(tmp_path / "map.pgm")
    (tmp_path / "map.yaml").write_text(content)
    with pytest.raises(ConfigError, match=match):
        load_map(tmp_path / "map.yaml")


def test_lidar_exact_against_map_cells(tmp_path):
    # A 4 x 4 m room of 0.1 m cells with a one-cell-thick border: inner walls at 0.1 and 3.9.
    pix = np.full((40, 40), 254, dtype=np.uint8)
    pix[0, :] = pix[-1, :] = pix[:, 0] = pix[:, -1] = 0
    Image.fromarray(pix).save(tmp_path / "room.pgm")
    (tmp_path / "room.yaml").write_text("image: room.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    geom = grid_to_geometry(load_map(tmp_path / "room.yaml"))
    spec = shared_params().lidar
    r = scan(np.array([[[1.0, 1.5, 0.0]]]), spec, segments=geom.segments[None])[0, 0]
    assert r[60] == pytest.approx(2.9, abs=1e-9)     # +x: wall face at x = 3.9
    assert r[0] == pytest.approx(0.9, abs=1e-9)      # -x: wall face at x = 0.1
    assert r[90] == pytest.approx(2.4, abs=1e-9)     # +y: wall face at y = 3.9
    assert r[30] == pytest.approx(1.4, abs=1e-9)     # -y: wall face at y = 0.1


def test_occupancy_grid_of_geometry():
    g = StaticGeometry(segments=np.array([[0.0, 0.52, 2.0, 0.52]]),
                       discs=np.array([[1.0, 1.5, 0.2]]), bounds=(0.0, 0.0, 2.0, 2.0))
    gm = occupancy_grid(g, 0.05)
    assert gm.shape == (40, 40)
    assert np.all(gm.data[10, :] == OCCUPIED) and not np.any(gm.data[9, :])
    cell = gm.world_to_cell(np.array([1.0, 1.5]))
    assert gm.data[cell[0], cell[1]] == OCCUPIED
    assert gm.data[gm.world_to_cell(np.array([1.0, 1.75]))[0], 20] == 0
    with pytest.raises(ValueError, match="resolution must be > 0"):
        occupancy_grid(g, 0.0)


def test_save_and_reload_and_map_scenario(tmp_path):
    sc = load_scenario("room", seed=2)
    gm = occupancy_grid(sc.geometry, 0.05)
    save_map(gm, tmp_path / "room.yaml")
    again = load_map(tmp_path / "room.yaml")
    np.testing.assert_array_equal(again.data, gm.data)
    s, g = sc.starts[0], sc.goals[0]
    (tmp_path / "s.yaml").write_text(
        "name: from_map\ngenerator: map\nrobots: 1\nparams:\n  map_file: room.yaml\n  robots:\n"
        f"    - {{start: [{s[0]}, {s[1]}, {s[2]}], goal: [{g[0]}, {g[1]}]}}\n")
    m = load_scenario(str(tmp_path / "s.yaml"))
    assert m.name == "from_map" and m.n == 1
    assert len(m.geometry.segments) > 0


def test_walls_on_the_max_bounds_are_rasterised():
    from giant_common.geometry import box_walls

    g = StaticGeometry(segments=box_walls(0.0, 0.0, 2.0, 1.0), bounds=(0.0, 0.0, 2.0, 1.0))
    gm = occupancy_grid(g, 0.05)
    assert gm.shape == (20, 40)
    for edge in (gm.data[0], gm.data[-1], gm.data[:, 0], gm.data[:, -1]):
        assert np.all(edge == OCCUPIED)
    assert not np.any(gm.data[1:-1, 1:-1])


THRESHOLDS = [(0.65, 0.196), (0.6, 0.2), (0.9, 0.1), (0.5, 0.25), (0.4, 0.1)]


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [0, 1])
@pytest.mark.parametrize("occ_t,free_t", THRESHOLDS)
def test_every_grey_level_decodes_as_nav2(tmp_path, mode, negate, occ_t, free_t):
    # (0.6, 0.2) and (0.5, 0.25) put grey levels exactly on a threshold in real arithmetic;
    # with occupied_thresh 0.4, level 153 is occupied in float64 but not in nav2's float32.
    pix = np.arange(256, dtype=np.uint8).reshape(16, 16)
    gm = load_map(write_map(tmp_path, pix, mode=mode, negate=negate,
                            occupied_thresh=occ_t, free_thresh=free_t))
    got = gm.data[::-1].ravel()                        # back to image order
    want = [nav2_cell(v, mode, bool(negate), occ_t, free_t) for v in range(256)]
    bad = [(v, int(got[v]), want[v]) for v in range(256) if got[v] != want[v]]
    assert bad == [], f"(grey, ours, nav2) differ: {bad[:10]}"


def test_decoding_anchors():
    # Values that need no reference: map_saver's trinary levels, and raw's unknown 255.
    def cells(**kw):
        return nav2_cell(**kw)
    assert [cells(v=v, mode="trinary", negate=False, occ_t=0.65, free_t=0.196)
            for v in (254, 205, 0)] == [0, -1, 100]
    assert [cells(v=v, mode="raw", negate=False, occ_t=0.65, free_t=0.196)
            for v in (0, 55, 100, 101, 200, 255)] == [0, 55, 100, -1, -1, -1]
    # scale: the in-between levels run from 0 up to 100 across the band, monotonically
    sc = [cells(v=v, mode="scale", negate=False, occ_t=0.65, free_t=0.196) for v in range(256)]
    assert sc[0] == 100 and sc[255] == 0 and sc[205] == 0 and 0 < sc[128] < 100
    assert all(a >= b for a, b in zip(sc, sc[1:], strict=False))


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
def test_alpha_and_colour_as_nav2(tmp_path, mode):
    # An LA PNG: pixels not fully opaque are unknown in trinary/scale; raw ignores alpha.
    grey = np.arange(256, dtype=np.uint8).reshape(16, 16)
    alpha = np.full((16, 16), 255, dtype=np.uint8)
    alpha[::3, ::2] = 254
    alpha[1::4] = 0
    Image.fromarray(np.dstack([grey, alpha]), mode="LA").save(tmp_path / "map.png")
    (tmp_path / "m.yaml").write_text(f"image: map.png\nresolution: 0.1\norigin: [0, 0, 0]\n"
                                     f"mode: {mode}\nnegate: 0\n")
    got = load_map(tmp_path / "m.yaml").data[::-1].ravel()
    want = [nav2_cell(int(v), mode, False, 0.65, 0.196, None if mode == "raw" else int(a))
            for v, a in zip(grey.ravel(), alpha.ravel(), strict=True)]
    np.testing.assert_array_equal(got, want)
    # A colour image whose pixels are grey decodes like the grey image.
    rgb = np.dstack([grey, grey, grey])
    Image.fromarray(rgb, mode="RGB").save(tmp_path / "map.png")
    got = load_map(tmp_path / "m.yaml").data[::-1].ravel()
    np.testing.assert_array_equal(got, [nav2_cell(v, mode, False, 0.65, 0.196)
                                        for v in range(256)])


# --------------------------------------------------------------------------- TurtleBot3 map
TB3 = Path(__file__).resolve().parents[2].parent / "shared" / "maps" / "turtlebot3_world"
needs_tb3 = pytest.mark.skipif(not (TB3 / "map.yaml").is_file(),
                               reason=f"{TB3} absent (the TurtleBot3 map lives in ../shared)")


def read_pgm(path: Path) -> np.ndarray:
    """A binary 8-bit PGM (P5) read by hand, without PIL."""
    raw = path.read_bytes()
    fields, pos = [], 0
    while len(fields) < 4:
        while raw[pos:pos + 1].isspace():
            pos += 1
        if raw[pos:pos + 1] == b"#":
            pos = raw.index(b"\n", pos)
            continue
        end = pos
        while not raw[end:end + 1].isspace():
            end += 1
        fields.append(raw[pos:end])
        pos = end
    assert fields[0] == b"P5" and fields[3] == b"255"
    w, h = int(fields[1]), int(fields[2])
    return np.frombuffer(raw[pos + 1:pos + 1 + w * h], dtype=np.uint8).reshape(h, w)


@needs_tb3
def test_turtlebot3_map_decodes_and_is_published_with_its_unknown_cells():
    gm = load_map(TB3 / "map.yaml")
    pix = read_pgm(TB3 / "map.pgm")[::-1]
    assert gm.shape == (384, 384) and gm.resolution == pytest.approx(0.05)
    assert gm.origin == (-10.0, -10.0)
    # map_saver's trinary levels: 254 free, 205 unknown, 0 occupied
    assert set(np.unique(pix)) <= {0, 205, 254}
    np.testing.assert_array_equal(gm.data == UNKNOWN, pix == 205)
    np.testing.assert_array_equal(gm.data == OCCUPIED, pix == 0)
    assert int((gm.data == UNKNOWN).sum()) == 138722
    # /map (world_grid of the world the simulator runs) is the loaded grid, unknown included
    published = world_grid(grid_to_geometry(gm), 0.05)
    np.testing.assert_array_equal(published.data, gm.data)
    assert published.origin == gm.origin and published.resolution == gm.resolution


def march(blocked: np.ndarray, res: float, origin, x: float, y: float, a: float,
          rmax: float) -> float:
    """Distance along a ray to the first blocked (or outside) cell: an exact grid traversal."""
    u, v = (x - origin[0]) / res, (y - origin[1]) / res
    du, dv = math.cos(a), math.sin(a)
    c, r = math.floor(u), math.floor(v)
    H, W = blocked.shape
    t = 0.0
    while t * res <= rmax:
        if not (0 <= r < H and 0 <= c < W) or blocked[r, c]:
            return min(t * res, rmax)
        tu = ((c + (du > 0)) - u) / du if du != 0 else math.inf
        tv = ((r + (dv > 0)) - v) / dv if dv != 0 else math.inf
        if tu < tv:
            t, c = tu, c + (1 if du > 0 else -1)
        else:
            t, r = tv, r + (1 if dv > 0 else -1)
    return rmax


@needs_tb3
@pytest.mark.parametrize("unknown", ["obstacle", "free"])
def test_lidar_exact_against_the_turtlebot3_cells(unknown):
    gm = load_map(TB3 / "map.yaml")
    geom = grid_to_geometry(gm, unknown)
    spec = shared_params().lidar
    rng = np.random.default_rng(4)
    free = np.argwhere(~geom.blocked)
    cells = free[rng.choice(len(free), 12, replace=False)]
    pts = np.column_stack([gm.origin[0] + (cells[:, 1] + rng.uniform(0.1, 0.9, 12)) * 0.05,
                           gm.origin[1] + (cells[:, 0] + rng.uniform(0.1, 0.9, 12)) * 0.05,
                           rng.uniform(-math.pi, math.pi, 12)])
    from giant_sim.lidar import beam_angles
    ranges = scan(pts[None], spec, segments=geom.segments[None])[0]
    rel = beam_angles(spec)
    for p, r in zip(pts, ranges, strict=True):
        want = [march(geom.blocked, 0.05, gm.origin, p[0], p[1], p[2] + b, spec.range_max)
                for b in rel]
        np.testing.assert_allclose(r, want, atol=1e-9, rtol=0)

"""map_server maps in, occupancy grids out, and exact LiDAR against map cells."""

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_common.robot import shared_params
from giant_sim.lidar import scan
from giant_sim.mapfile import load_map, save_map
from giant_sim.occupancy import OCCUPIED, UNKNOWN, grid_to_geometry, occupancy_grid
from giant_sim.scenarios import load_scenario
from PIL import Image

from giant_common.config import ConfigError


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

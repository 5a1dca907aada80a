"""sim_node on a real map_server map (the TurtleBot3 world, ../shared/maps): ``/map`` is the
loaded grid with its unknown cells, as map_server would publish it, and a start in the grey
area stops the node with a message that says where and why."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rosutil import CONFIG, executable, node_process, spin_until

rclpy = pytest.importorskip("rclpy")
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

TB3 = Path(__file__).resolve().parents[2].parent / "shared" / "maps" / "turtlebot3_world"
pytestmark = pytest.mark.skipif(not (TB3 / "map.yaml").is_file(),
                                reason=f"{TB3} absent (the TurtleBot3 map lives in ../shared)")
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def scenario(tmp_path: Path, start0: tuple[float, float]) -> str:
    path = tmp_path / "tb3.yaml"
    path.write_text(
        f"name: tb3\ngenerator: map\nparams:\n  map_file: {TB3 / 'map.yaml'}\n  robots:\n"
        f"    - {{start: [{start0[0]}, {start0[1]}, 0.0], goal: [2.0, 0.5]}}\n"
        "    - {start: [0.55, -1.7, 1.57], goal: [-0.55, 1.7]}\n")
    return str(path)


def pgm_values(path: Path, width: int, height: int) -> np.ndarray:
    """An 8-bit binary PGM's pixels, bottom row first: the last width x height bytes."""
    raw = path.read_bytes()
    assert raw[:2] == b"P5"
    return np.frombuffer(raw[-width * height:], dtype=np.uint8).reshape(height, width)[::-1]


def test_map_topic_is_the_loaded_grid_with_unknown_cells(tmp_path):
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f"map_probe_{int(time.time() * 1000) % 100000}", context=ctx)
    maps: list[OccupancyGrid] = []
    node.create_subscription(OccupancyGrid, "/map", maps.append, LATCHED)
    args = ["--ros-args", "--params-file", str(CONFIG / "sim.yaml"), "--params-file",
            str(CONFIG / "robot.yaml"), "-p", f"scenario:={scenario(tmp_path, (-2.0, -0.5))}"]
    try:
        with node_process("sim_node", *args, log=tmp_path / "sim.log") as proc:
            assert spin_until(node, lambda: maps, 30.0, proc), (tmp_path / "sim.log").read_text()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    m = maps[-1]
    assert (m.info.width, m.info.height) == (384, 384)
    assert m.info.resolution == pytest.approx(0.05)
    assert (m.info.origin.position.x, m.info.origin.position.y) == (-10.0, -10.0)
    data = np.array(m.data, dtype=np.int8).reshape(384, 384)
    pix = pgm_values(TB3 / "map.pgm", 384, 384)       # map_saver: 254 free, 205 unknown, 0 occupied
    np.testing.assert_array_equal(data, np.select([pix == 254, pix == 0], [0, 100], -1))
    assert int((data == -1).sum()) == 138722


def test_start_in_the_grey_area_is_refused(tmp_path):
    r = subprocess.run([executable("sim_node"), "--ros-args", "-p",
                        f"scenario:={scenario(tmp_path, (-5.0, -5.0))}"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "robot 0 start (-5.000, -5.000) is in unknown space" in r.stderr

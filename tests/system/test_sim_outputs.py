"""Pictures and the headless demo."""

import json
import subprocess

import numpy as np
from giant_sim.render import render_gif, render_png
from giant_sim.scenarios import load_scenario
from PIL import Image
from rosutil import executable


def test_png_and_gif(tmp_path):
    sc = load_scenario("doorway", seed=0)
    traj = np.stack([sc.starts + [0.01 * t, 0.0, 0.0] for t in range(30)])
    png = render_png(tmp_path / "a.png", sc.geometry, traj, sc.goals, 0.2)
    gif = render_gif(tmp_path / "a.gif", sc.geometry, traj, sc.goals, 0.2, every=3)
    with Image.open(png) as im:
        assert im.size[0] > 300 and im.getextrema() != ((255, 255), (255, 255), (255, 255))
    with Image.open(gif) as im:
        assert im.n_frames == 10
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_demo_writes_picture_and_metrics(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run([executable("giant_demo"), "--agents", "6", "--output-dir", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "demo.json").read_text())
    assert summary["robots"] == 6
    total = summary["success_rate"] + summary["collision_rate"] + summary["stuck_rate"]
    assert abs(total - 1.0) < 1e-9
    assert (out / "demo.png").stat().st_size > 1000 and (out / "demo.gif").exists()


def test_demo_bad_input_writes_nothing(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run([executable("giant_demo"), "--scenario", "moon", "--output-dir", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "unknown scenario 'moon'" in r.stderr and "circle_eval" in r.stderr
    assert not out.exists()


def test_bench_sim_section_prints_json():
    r = subprocess.run([executable("giant_bench"), "sim"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    sim = json.loads(r.stdout)["sim"]
    assert set(sim) == {"step_ms_40_circle", "step_ms_40_random", "batch_robot_steps_per_s"}
    assert all(v > 0 for v in sim.values())
    bad = subprocess.run([executable("giant_bench"), "nosuch"], capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and "available" in bad.stderr

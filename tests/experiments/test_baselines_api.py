"""The policy interface (policy_api) and the baselines' configuration."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from giant_common.geometry import StaticGeometry
from giant_common.robot import shared_params
from giant_experiments.baselines import BASELINES, make_baseline
from giant_experiments.baselines.config import load_baseline_config

from giant_common.config import ConfigError, config_dir
from giant_local_nav import policy_api as api

SRC = Path(api.__file__).resolve().parent


def step_for(n: int = 2) -> api.StepInput:
    poses = np.column_stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)])
    paths = [np.array([[float(i), 0.0], [float(i), 5.0]]) for i in range(n)]
    return api.StepInput(np.full((n, 120), 3.5), poses, np.zeros((n, 2)),
                         np.array([[float(i), 5.0] for i in range(n)]), paths,
                         api.running_targets(paths, poses[:, :2], 5),
                         [np.zeros((0, 4)) for _ in range(n)], np.ones(n, bool))


def test_running_target_is_nearest_plus_horizon_clamped():
    path = np.column_stack([np.arange(10.0), np.zeros(10)])
    t = api.running_targets([path, path, np.zeros((0, 2))],
                            np.array([[2.2, 0.4], [8.9, 0.0], [0.0, 0.0]]), 5)
    assert t[0].tolist() == [7.0, 0.0]                 # nearest index 2, + 5
    assert t[1].tolist() == [9.0, 0.0]                 # clamped to the end
    assert np.all(np.isnan(t[2]))                      # no path, no target


def test_validate_names_the_bad_field():
    s = step_for()
    assert s.validate() is s
    s.targets = np.zeros((3, 2))
    with pytest.raises(ValueError, match="targets"):
        s.validate()
    s = step_for()
    s.neighbours[1] = np.zeros((2, 3))
    with pytest.raises(ValueError, match=r"neighbours\[1\]"):
        s.validate()


def test_finalize_commands_clamps_and_stops():
    robot = shared_params().robot
    s = step_for(4)
    s.active[2] = False
    s.paths[3] = np.zeros((0, 2))
    c = api.finalize_commands(np.array([[2.0, -3.0], [np.nan, 0.1], [0.5, 0.5], [0.5, 0.5]]),
                              s, robot)
    assert c.tolist() == [[robot.v_max, -robot.w_max], [0, 0], [0, 0], [0, 0]]
    with pytest.raises(ValueError):
        api.finalize_commands(np.zeros((3, 2)), s, robot)


def test_robot_overrides():
    robot = shared_params().robot

    class Fast:
        robot_overrides = {"w_max": 3.0}

    class Bad:
        robot_overrides = {"w_maximum": 3.0}

    assert api.robot_params_for(Fast(), robot).w_max == 3.0
    assert api.robot_params_for(object(), robot) == robot
    with pytest.raises(ValueError, match="w_maximum"):
        api.robot_params_for(Bad(), robot)


def test_perceived_neighbours_exclude_self_and_noise_is_bounded():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0]])
    vel = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    exact = api.perceived_neighbours(pos, vel, max_range=5.0)
    assert exact[0].tolist() == [[1.0, 0.0, 0.0, 1.0]]
    assert exact[2].shape == (0, 4)
    noisy = api.perceived_neighbours(pos, vel, np.random.default_rng(0), 0.1, 0.1)
    assert noisy[0].shape == (2, 4)
    assert np.abs(noisy[0] - np.array([[1.0, 0, 0, 1], [10, 0, 0, 0]])).max() <= 0.1
    assert not np.allclose(noisy[0][0], noisy[2][1])     # each observer draws its own noise


def test_neighbours_are_closest_points_and_centres_come_back():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, -2.0]])
    vel = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.0]])
    nb = api.perceived_neighbours(pos, vel, radius=0.2)
    np.testing.assert_allclose(nb[0][:, :2], [[0.8, 0.0], [0.0, -1.8]])   # facing robot 0
    np.testing.assert_allclose(nb[1][0, :2], [0.2, 0.0])                  # facing robot 1
    for i in range(3):
        back = api.neighbour_centres(nb[i], pos[i], 0.2)
        np.testing.assert_allclose(back[:, :2], np.delete(pos, i, axis=0), atol=1e-12)
        np.testing.assert_array_equal(back[:, 2:], np.delete(vel, i, axis=0))


def test_straight_paths_run_from_start_to_goal():
    p = api.straight_paths(np.array([[0.0, 0.0, 0.0]]), np.array([[3.0, 4.0]]), 0.35)[0]
    assert p[0].tolist() == [0.0, 0.0] and p[-1].tolist() == [3.0, 4.0]
    assert np.diff(p, axis=0).__abs__().sum(axis=1).max() <= 0.35 * np.sqrt(2)


@pytest.mark.parametrize("name", BASELINES)
def test_baselines_implement_the_policy_protocol(name):
    policy = make_baseline(name)
    assert isinstance(policy, api.Policy) and policy.name == name
    with pytest.raises(RuntimeError, match="before reset"):
        policy.act(step_for())
    policy.reset(api.EpisodeContext.from_params(StaticGeometry(), 2))
    assert policy.act(step_for()).shape == (2, 2)


def test_unknown_baseline_lists_the_choices():
    with pytest.raises(ValueError, match="nh-orca"):
        make_baseline("orca")


def test_config_file_is_complete_and_checked(tmp_path):
    cfg = load_baseline_config()
    assert cfg.nh_orca.tracking_time_s > 0 and cfg.ga3c_cadrl.max_others == 19
    doc = yaml.safe_load((config_dir() / "baselines.yaml").read_text())
    bad = tmp_path / "bad.yaml"
    doc["/**"]["ros__parameters"]["nh_orca"]["tracking_time_s"] = -1.0
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="tracking_time_s"):
        load_baseline_config(bad)
    doc["/**"]["ros__parameters"]["nh_orca"]["tracking_time_s"] = 0.4
    doc["/**"]["ros__parameters"]["ga3c_cadrl"]["max_other"] = 3
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="max_other"):
        load_baseline_config(bad)
    del doc["/**"]["ros__parameters"]["ga3c_cadrl"]["max_other"]
    for section, key, value, says in (
            ("nh_orca", "min_tracking_error_m", 0.5, r"<= tracking_error_m \(0\.1\)"),
            ("nh_orca", "polygon_samples", 2.5, r"an integer >= 8"),
            ("ga3c_cadrl", "max_others", 20, r"an integer in \[0, 19\] \(the checkpoint"),
            ("ga3c_cadrl", "sensing_horizon_m", float("nan"), r"a number > 0")):
        good = doc["/**"]["ros__parameters"][section][key]
        doc["/**"]["ros__parameters"][section][key] = value
        bad.write_text(yaml.safe_dump(doc))
        with pytest.raises(ConfigError, match=rf"parameter '{section}\.{key}' must be {says}"):
            load_baseline_config(bad)
        doc["/**"]["ros__parameters"][section][key] = good
    del doc["/**"]["ros__parameters"]["nh_orca"]["disc_sides"]
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=r"'nh_orca\.disc_sides' is missing"):
        load_baseline_config(bad)


def test_interface_and_baselines_never_import_rclpy_or_torch():
    # ga3c_reference.py is the one-time TensorFlow tool; nothing imports it at run time.
    files = [SRC / "policy_api.py", *sorted((SRC / "baselines").glob("*.py"))]
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for n in names:
                top = n.split(".")[0]
                allowed = f.name == "ga3c_reference.py" and top in ("tensorflow",
                                                                     "gym_collision_avoidance")
                assert top not in ("rclpy", "torch", "tensorflow", "gym_collision_avoidance") \
                    or allowed, (f.name, n)
    code = ("import sys, giant_local_nav.policy_api, giant_experiments.baselines.nh_orca, "
            "giant_experiments.baselines.ga3c_cadrl; "
            "print([m for m in ('rclpy', 'torch', 'tensorflow') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == "[]"

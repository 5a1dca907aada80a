"""planner.yaml / robot.yaml loading and parameter checks (one source of truth, clear errors)."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess

import pytest
import yaml
from giant_planner.errors import ConfigError
from giant_planner.params import (
    NodeSettings,
    PlannerParams,
    config_dir,
    load_params,
    node_defaults,
    robot_radius,
)
from rosutil import CONFIG, executable

from giant_common.config import param_names


def test_defaults_come_from_the_yaml_files():
    planner_yaml = yaml.safe_load((CONFIG / "planner.yaml").read_text())
    block = planner_yaml["planner_node"]["ros__parameters"]
    robot = yaml.safe_load((CONFIG / "robot.yaml").read_text())["/**"]["ros__parameters"]
    p = load_params()
    assert p.robot_radius == robot["robot"]["radius"]
    assert p.safety_margin == block["inflation"]["safety_margin"]
    assert p.path_spacing == block["path"]["spacing"]
    assert p.inflation_radius == pytest.approx(p.robot_radius + p.safety_margin)
    d = node_defaults()
    assert d["robot.radius"] == robot["robot"]["radius"] and d["grid.unknown"] == "obstacle"
    assert set(param_names(PlannerParams)) | set(param_names(NodeSettings)) == set(d)
    assert "num_robots" not in d       # giant_common.ros declares it (README order, -p wins)


def test_config_dir_follows_env(tmp_path, monkeypatch):
    for f in ("planner.yaml", "robot.yaml"):
        shutil.copy(CONFIG / f, tmp_path / f)
    text = (tmp_path / "robot.yaml").read_text().replace("radius: 0.2 ", "radius: 0.35 ")
    (tmp_path / "robot.yaml").write_text(text)
    monkeypatch.setenv("GIANT_CONFIG_DIR", str(tmp_path))
    assert config_dir() == tmp_path
    assert robot_radius() == 0.35 and load_params().robot_radius == 0.35


@pytest.mark.parametrize(("change", "words"), [
    ({"unknown": "maybe"},
     "parameter 'grid.unknown' must be one of ['obstacle', 'free'], got 'maybe'"),
    ({"free_threshold": 70}, "grid.occupied_threshold"),
    ({"safety_margin": -0.1}, "inflation.safety_margin"),
    ({"path_spacing": 0.0}, "path.spacing"),
    ({"robot_radius": 0.0}, "robot.radius"),
])
def test_bad_values_name_the_parameter(change, words):
    with pytest.raises(ConfigError) as e:
        dataclasses.replace(load_params(), **change)
    assert words in str(e.value)


def test_from_ros_type_errors_name_the_parameter():
    values = node_defaults()
    values["path.shortcut"] = "yes"
    with pytest.raises(ConfigError,
                       match="parameter 'path.shortcut' must be true or false, got 'yes'"):
        PlannerParams.from_ros(values)
    values = node_defaults()
    del values["search.snap_tolerance"]
    with pytest.raises(ConfigError, match="parameter 'search.snap_tolerance' is missing"):
        PlannerParams.from_ros(values)
    values = node_defaults()
    values["inflation.safety_margin"] = 0      # an int where a float is declared: accepted
    assert PlannerParams.from_ros(values).safety_margin == 0.0


def test_node_exits_with_clear_message_on_bad_parameter():
    out = subprocess.run([executable("planner_node"), "--ros-args", "-p", "grid.unknown:=maybe"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "parameter 'grid.unknown'" in out.stderr and "obstacle" in out.stderr
    assert "Traceback" not in out.stderr


def test_core_imports_neither_rclpy_nor_giant_sim():
    import sys

    code = ("import sys, giant_planner.planner, giant_planner.params, giant_planner.grid; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'giant_sim')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr

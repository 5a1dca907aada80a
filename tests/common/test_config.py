"""The workspace's one configuration loader (giant_common.config) and robot selection
(giant_common.ros): strict coercion by type hints, declared ranges, one error wording."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import pytest
from giant_common.ros import served_namespaces, set_yaw, yaw_of

from giant_common import config as cfg
from giant_common.config import (
    NON_NEGATIVE,
    Checked,
    ConfigError,
    choice,
    from_params,
    in_range,
    param,
    to_params,
)


@dataclass(frozen=True)
class Inner(Checked):
    gain: float = param(check=in_range(0.0, 1.0, hi_open=True))
    steps: int = param(3, check=in_range(1))


@dataclass(frozen=True)
class Outer(Checked):
    mode: str = param(check=choice("fast", "slow"))
    enabled: bool = param()
    margin: float = param(ros="safety.margin_m", check=NON_NEGATIVE, note="m")
    inner: Inner = param()
    flat: Inner = param(ros="")          # its fields at the top level
    window: tuple[float, float] = param((0.0, 1.0))
    names: tuple[str, ...] = param(())

    def __post_init__(self) -> None:
        super().__post_init__()
        cfg.need(self.window[0] <= self.window[1], "window", "[low, high] with low <= high",
                 list(self.window))


GOOD = {"mode": "fast", "enabled": False, "safety": {"margin_m": 0}, "inner": {"gain": 0.5},
        "gain": 0.25, "steps": 2}


def test_nested_and_dotted_blocks_give_the_same_typed_result():
    nested = from_params(Outer, GOOD, "x.yaml")
    dotted = from_params(Outer, cfg.flatten(GOOD), "x.yaml")
    assert nested == dotted
    assert nested.margin == 0.0 and isinstance(nested.margin, float)   # int accepted as number
    assert nested.inner == Inner(0.5, 3) and nested.flat == Inner(0.25, 2)
    assert nested.window == (0.0, 1.0) and nested.names == ()
    assert to_params(nested) == {"mode": "fast", "enabled": False, "safety.margin_m": 0.0,
                                 "inner.gain": 0.5, "inner.steps": 3, "gain": 0.25,
                                 "steps": 2, "window": [0.0, 1.0], "names": []}
    assert from_params(Outer, to_params(nested)) == nested          # round trip


@pytest.mark.parametrize(("change", "text"), [
    ({"enabled": "false"}, "x.yaml: parameter 'enabled' must be true or false, got 'false'"),
    ({"enabled": 0}, "parameter 'enabled' must be true or false, got 0"),
    ({"mode": "medium"}, "parameter 'mode' must be one of ['fast', 'slow'], got 'medium'"),
    ({"steps": 1.5}, "parameter 'steps' must be an integer >= 1, got 1.5"),
    ({"steps": 0}, "parameter 'steps' must be an integer >= 1, got 0"),
    ({"steps": True}, "parameter 'steps' must be an integer >= 1, got True"),
    ({"gain": 1.0}, "parameter 'gain' must be a number in [0, 1), got 1.0"),
    ({"gain": math.nan}, "parameter 'gain' must be a number in [0, 1), got nan"),
    ({"gain": "0.5"}, "parameter 'gain' must be a number in [0, 1), got '0.5'"),
    ({"safety": {"margin_m": -1}}, "parameter 'safety.margin_m' must be a number >= 0 (m), got -1"),
    ({"window": [1.0]}, "parameter 'window' must be a list of 2 (a number, a number)"),
    ({"window": [2.0, 1.0]}, "x.yaml: parameter 'window' must be [low, high] with low <= high"),
    ({"names": "robot_0"}, "parameter 'names' must be a list of (a string), got 'robot_0'"),
    ({"inner": {"gain": 2}}, "parameter 'inner.gain' must be a number in [0, 1), got 2"),
])
def test_every_error_names_source_parameter_and_accepted_values(change, text):
    with pytest.raises(ConfigError) as e:
        from_params(Outer, {**GOOD, **change}, "x.yaml")
    assert text in str(e.value)


def test_missing_and_unknown_parameters():
    block = {k: v for k, v in GOOD.items() if k != "mode"}
    with pytest.raises(ConfigError, match=r"x.yaml: parameter 'mode' is missing"):
        from_params(Outer, block, "x.yaml")
    with pytest.raises(ConfigError, match=r"unknown parameter\(s\) \['inner.gian'\]"):
        from_params(Outer, {**GOOD, "inner": {"gain": 0.5, "gian": 1}}, "x.yaml")
    assert from_params(Outer, {**GOOD, "other.reader": 1}, unknown="ignore").mode == "fast"


def test_direct_construction_and_replace_are_checked_too():
    good = from_params(Outer, GOOD)
    with pytest.raises(ConfigError, match="parameter 'safety.margin_m' must be a number >= 0"):
        dataclasses.replace(good, margin=-0.1)
    assert dataclasses.replace(good, window=[0, 2]).window == (0.0, 2.0)    # normalised


def test_with_overrides_by_ros_name():
    good = from_params(Outer, GOOD)
    assert cfg.with_overrides(good, {"inner.steps": 7}).inner.steps == 7
    with pytest.raises(ConfigError, match="nope"):
        cfg.with_overrides(good, {"inner.nope": 1})


def test_check_helpers_and_numpy_scalars():
    np = pytest.importorskip("numpy")
    assert cfg.check_range("a", 0.5, 0, 1) == 0.5
    with pytest.raises(ConfigError, match=r"parameter 'a' must be a number in \(0, 1\], got 0"):
        cfg.check_range("a", 0, 0, 1, lo_open=True)
    with pytest.raises(ConfigError, match=r"must be one of \['x'\], got 'y'"):
        cfg.check_choice("b", "y", ["x"])
    assert from_params(Inner, {"gain": np.float32(0.5), "steps": np.int64(4)}) == Inner(0.5, 4)


def test_load_reads_a_ros_parameter_file(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("my_node:\n  ros__parameters:\n    gain: 0.5\n")
    assert cfg.load(Inner, f, "my_node") == Inner(0.5, 3)
    assert cfg.load(Inner, f, "my_node", extra={"steps": 9}).steps == 9
    with pytest.raises(ConfigError, match="expected 'other: ros__parameters:'"):
        cfg.load(Inner, f, "other")


def test_served_namespaces_one_set_of_checks():
    assert served_namespaces([], 3) == ["robot_0", "robot_1", "robot_2"]
    assert served_namespaces(["/robot_7/"], 3) == ["robot_7"]          # the list wins
    assert served_namespaces([], 0, "/robot_0") == [""]                # its own namespace
    with pytest.raises(ConfigError, match="no robot to serve"):
        served_namespaces([], 0, "/")
    with pytest.raises(ConfigError, match="parameter 'num_robots' must be an integer >= 0"):
        served_namespaces([], -3, "/robot_0")
    with pytest.raises(ConfigError, match="parameter 'num_robots'"):
        served_namespaces([], True)
    for bad in (["robot 0"], ["a", "a"], "robot_0", [1]):
        with pytest.raises(ConfigError, match="parameter 'robot_namespaces'"):
            served_namespaces(bad, 0)


class _Q:
    x = y = z = 0.0
    w = 1.0


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, math.pi - 1e-6, -math.pi + 1e-6])
def test_yaw_round_trip(yaw):
    q = set_yaw(_Q(), yaw)
    assert math.isclose(q.z * q.z + q.w * q.w, 1.0, abs_tol=1e-12)
    assert math.isclose(yaw_of(q), yaw, abs_tol=1e-9)

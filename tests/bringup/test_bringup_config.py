"""``config/bringup.yaml``: every key is required and checked, errors name the key and the
accepted values (the workspace's one loader), ``parameters`` keeps dotted ROS names."""

from __future__ import annotations

import pytest
import yaml
from giant_bringup.stack.config import from_mapping, load_config

from giant_common.config import ConfigError, config_dir


def test_overrides_are_checked_by_key_with_the_accepted_values() -> None:
    for override, says in (
            ({"clock": "fast"}, r"'clock' must be one of \['lockstep', 'realtime'\], got 'fast'"),
            ({"agents": -1}, r"'agents' must be an integer >= 0 \(0: the scenario's own count\)"),
            ({"variant": "drl_nav"}, r"'variant' must be one of \['giant', 'no_gp', 'no_gnn'\]"),
            ({"respawn.enabled": "yes"}, r"'respawn\.enabled' must be true or false, got 'yes'"),
            ({"output_name": "a/b"}, r"'output_name' must be a file name without '/'"),
            ({"timeouts.nope": 1.0}, r"unknown parameter\(s\) \['timeouts\.nope'\]; "
                                     r"accepted: .*'timeouts\.ready_s'"),
            ({"timeouts.stop_sigint_s": 4.0}, r"stop_sigint_s \+ stop_sigterm_s must be <= 4\.5")):
        with pytest.raises(ConfigError, match=says):
            load_config(overrides=override)


def test_every_key_is_required_and_parameters_keep_ros_names() -> None:
    cfg = load_config(overrides={"parameters.planner.replan.distance": 0.0, "agents": 3})
    assert cfg.parameters.planner == {"replan.distance": 0.0} and cfg.agents == 3
    assert cfg.parameters.sim == {}
    doc = yaml.safe_load((config_dir() / "bringup.yaml").read_text())
    assert from_mapping(doc, "f.yaml") == load_config()
    for drop, says in ((("render", "gif"), r"'render\.gif' is missing"),
                       (("parameters",), r"'parameters' is missing"),
                       (("parameters", "tracker"), r"missing keys \['tracker'\]")):
        d = yaml.safe_load((config_dir() / "bringup.yaml").read_text())
        node = d
        for k in drop[:-1]:
            node = node[k]
        del node[drop[-1]]
        with pytest.raises(ConfigError, match=says):
            from_mapping(d, "f.yaml")

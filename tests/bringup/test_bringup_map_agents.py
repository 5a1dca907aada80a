"""giant_bringup's robot count for a map scenario: its robot list unless asked otherwise."""

from __future__ import annotations

import numpy as np
import pytest
from giant_bringup.stack.cli import main
from giant_bringup.stack.config import load_config
from giant_sim.scenarios import ScenarioError, load_scenario
from PIL import Image


@pytest.fixture
def map_scenario(tmp_path):
    pix = np.full((60, 60), 254, dtype=np.uint8)       # a 6 m x 6 m room, 0.1 m cells
    pix[0, :] = pix[-1, :] = pix[:, 0] = pix[:, -1] = 0
    Image.fromarray(pix).save(tmp_path / "room.pgm")
    (tmp_path / "room.yaml").write_text(
        "image: room.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    path = tmp_path / "two.yaml"
    path.write_text("name: two\ngenerator: map\nparams:\n  map_file: room.yaml\n  robots:\n"
                    "    - {start: [1.0, 1.0, 0.0], goal: [5.0, 5.0]}\n"
                    "    - {start: [5.0, 1.0, 0.0], goal: [1.0, 5.0]}\n")
    return str(path)


def test_default_agents_of_a_map_scenario_is_its_list(map_scenario):
    assert load_config().agents == 10                   # bringup.yaml's default...
    cfg = load_config(overrides={"scenario": map_scenario})
    assert cfg.agents == 0                              # ...gives way to the scenario's list
    assert load_scenario(cfg.scenario, agents=cfg.agents or None).n == 2
    assert load_config(overrides={"scenario": "doorway_eval"}).agents == 10


def test_explicit_other_agents_is_an_error(map_scenario, capsys):
    cfg = load_config(overrides={"scenario": map_scenario, "agents": 5})
    assert cfg.agents == 5
    with pytest.raises(ScenarioError, match="lists 2 robots, asked for 5"):
        load_scenario(cfg.scenario, agents=cfg.agents)
    assert main(["--scenario", map_scenario, "--agents", "5"]) == 2
    assert "lists 2 robots, asked for 5" in capsys.readouterr().err

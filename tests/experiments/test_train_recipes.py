"""The training recipes: the paper's (Table I), the shipped one, DRL-Nav's as trained, and
the knobs the shipped one uses (lighter critic, wall-clock cap, training seeds)."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from giant_common.robot import shared_params  # noqa: E402
from giant_experiments.evaluation import splits  # noqa: E402
from giant_experiments.network import ActorCritic, NetConfig  # noqa: E402
from giant_experiments.training.config import from_dict, load_train_config  # noqa: E402
from giant_experiments.training.tasks import make_task  # noqa: E402
from giant_experiments.training.train import Trainer  # noqa: E402
from giant_sim.scenarios import load_scenario  # noqa: E402

from giant_common.config import ConfigError, config_dir  # noqa: E402

CONFIG = config_dir()
MODELS = Path(__file__).resolve().parents[2] / "src/giant_local_nav/giant_local_nav/models"


def test_paper_recipe_is_table_one():
    """config/train_paper.yaml holds the paper's Table I, PPO from scratch."""
    cfg = load_train_config(CONFIG / "train_paper.yaml")
    p, r = cfg.ppo, cfg.reward
    assert (p.lr_critic, p.lr_actor, p.entropy, p.gamma, p.gae_lambda, p.epochs, p.clip) == (
        4e-4, 2e-5, 0.0, 0.99, 0.95, 10, 0.2)
    assert (r.progress, r.social, r.personal_space, r.goal, r.collision) == (
        2.5, -0.25, 0.3, 15.0, -25.0)
    assert cfg.bc.robot_steps == 0 and p.critic_scale == 1.0
    assert list(cfg.env.scenarios) == ["random", "circle", "plus", "doorway", "room", "hallway"]


def test_shipped_recipe_differs_from_the_paper_only_in_declared_fields():
    """The two recipes share the objective; the shipped one changes epochs, batch sizes, the
    critic's width, the warm start, the training scenarios and one added reward term, the
    walls' r_static (the README's list)."""
    ship = load_train_config(CONFIG / "train.yaml").to_dict()
    paper = load_train_config(CONFIG / "train_paper.yaml").to_dict()
    assert paper["reward"]["static"] == 0.0 and ship["reward"]["static"] < 0.0
    for r in (ship["reward"], paper["reward"]):
        r.pop("static")
    assert ship["reward"] == paper["reward"]
    same = ("gamma", "gae_lambda", "clip", "entropy", "max_grad_norm")
    assert {k: ship["ppo"][k] for k in same} == {k: paper["ppo"][k] for k in same}
    assert ship["max_wall_h"] == paper["max_wall_h"] > 0
    s, p = ship["ppo"], paper["ppo"]
    assert s["epochs"] < p["epochs"]
    # fewer epochs, larger steps: how far a sample moves the actor stays about the paper's
    assert 0.5 <= (s["lr_actor"] * s["epochs"]) / (p["lr_actor"] * p["epochs"]) <= 2.0
    assert set(paper["env"]["scenarios"]) < set(ship["env"]["scenarios"])


def test_drl_nav_recipe_is_the_one_its_model_was_trained_with():
    """config/train_drl_nav.yaml = the config recorded in the shipped drl_nav model card, and
    the card's first command trained from that file (only ``--output-dir`` may differ)."""
    card = (MODELS / "drl_nav.md").read_text()
    trained = json.loads(re.search(r"## Config\n\n```json\n(.*?)```", card, re.S).group(1))
    recipe = load_train_config(CONFIG / "train_drl_nav.yaml").to_dict()
    assert "`giant_train --config config/train_drl_nav.yaml " in card
    for d in (trained, recipe):
        d.pop("output_dir")
        d["env"]["scenarios"] = list(d["env"]["scenarios"])
    assert recipe == trained


def test_scaled_critic_is_lighter_and_leaves_the_actor_alone():
    full = ActorCritic("giant")
    light = ActorCritic("giant", critic=NetConfig().scaled(0.5))
    count = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    assert count(light.actor) == count(full.actor)
    assert count(light.critic) < 0.4 * count(full.critic)
    assert NetConfig().scaled(1.0) == NetConfig()
    # the trained task builds the critic the config asks for
    cfg = from_dict({"ppo": {"critic_scale": 0.5}})
    model = make_task(cfg, shared_params()).build_model()
    assert count(model.critic) == count(light.critic)
    with pytest.raises(ConfigError, match="critic_scale"):
        from_dict({"ppo": {"critic_scale": 0.0}})


class _Scripted:
    """A generator stand-in whose integers() returns scripted values."""

    def __init__(self, values):
        self.values = list(values)

    def integers(self, *_):
        return self.values.pop(0)


def test_training_seeds_avoid_test_and_dev_suite_seeds():
    forbidden = [splits.TEST_FIRST_SEED, 99_999, splits.DEV_FIRST_SEED, splits.TRAIN_MIN_SEED - 1]
    assert splits.training_seed(_Scripted([*forbidden, 5])) == 5
    assert splits.training_seed(_Scripted([splits.TRAIN_MIN_SEED])) == splits.TRAIN_MIN_SEED
    rng = np.random.default_rng(0)
    draws = [splits.training_seed(rng) for _ in range(2000)]
    assert not any(splits.TEST_FIRST_SEED <= s < splits.TRAIN_MIN_SEED for s in draws)


def test_wall_clock_cap_ends_training(tmp_path):
    cfg = from_dict({"seed": 1, "threads": 1, "output_dir": str(tmp_path), "max_wall_h": 0.5,
                     "env": {"worlds": 1, "max_robots": 2,
                             "robots": {n: [1, 2] for n in ("random", "circle", "plus",
                                                            "doorway", "room", "hallway")}},
                     "bc": {"robot_steps": 0}, "ppo": {"robot_steps": 1e9}})
    tr = Trainer(cfg, tmp_path, torch.device("cpu"))
    assert not tr.done()
    tr.state["wall_s"] = 0.5 * 3600 - 1
    assert not tr.done()
    tr.state["wall_s"] = 0.5 * 3600
    assert tr.done()


def test_annealed_learning_rates_fall_with_the_spent_budget(tmp_path):
    """ppo.anneal_lr: each PPO update runs at lr x (1 - spent fraction of the budget), the
    wall cap's (training + evaluation time) or the PPO steps', whichever is further; off,
    the rates stay as configured."""
    def trainer(anneal):
        cfg = from_dict({"seed": 1, "threads": 1, "output_dir": str(tmp_path), "max_wall_h": 1.0,
                         "env": {"worlds": 1, "max_robots": 2,
                                 "robots": {n: [1, 2] for n in ("random", "circle", "plus",
                                                                "doorway", "room", "hallway")}},
                         "bc": {"robot_steps": 0},
                         "ppo": {"robot_steps": 1e9, "rollout_steps": 4, "minibatch": 8,
                                 "epochs": 1, "anneal_lr": anneal}})
        return Trainer(cfg, tmp_path, torch.device("cpu"))

    tr = trainer(True)
    tr.state.update(wall_s=1800.0, eval_s=900.0)          # 3/4 of the hour spent
    tr.ppo_round()
    assert tr.opt_actor.param_groups[0]["lr"] == pytest.approx(0.25 * tr.cfg.ppo.lr_actor)
    assert tr.opt_critic.param_groups[0]["lr"] == pytest.approx(0.25 * tr.cfg.ppo.lr_critic)
    tr.state.update(wall_s=0.0, eval_s=0.0, ppo_steps=0.9e9)   # or the steps' 90 %
    tr.ppo_round()
    assert tr.opt_actor.param_groups[0]["lr"] == pytest.approx(0.1 * tr.cfg.ppo.lr_actor)
    off = trainer(False)
    off.state.update(wall_s=1800.0, eval_s=900.0)
    off.ppo_round()
    assert off.opt_actor.param_groups[0]["lr"] == off.cfg.ppo.lr_actor


@pytest.mark.parametrize("name", ["doorway_train", "room_train"])
def test_training_scenarios_lay_out_at_their_crowd_sizes(name):
    cfg = load_train_config(CONFIG / "train.yaml")
    lo, hi = cfg.env.robots[name]
    for n in (lo, hi):
        sc = load_scenario(name, agents=n, seed=splits.TRAIN_MIN_SEED + n)
        assert sc.n == n
        assert len(sc.geometry.segments) > 4      # walls beyond the outer box

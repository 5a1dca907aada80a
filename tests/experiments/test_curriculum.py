"""The scenario curriculum: uniform draws as before, adaptive draws toward failing scenarios,
its success averages, its errors, and the per-scenario log of a training run."""

import csv

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from giant_experiments.training.config import from_dict  # noqa: E402
from giant_experiments.training.curriculum import ScenarioCurriculum  # noqa: E402

from giant_common.config import ConfigError  # noqa: E402

NAMES = ["random", "circle", "doorway", "room"]


def test_uniform_draws_exactly_what_rng_choice_drew():
    """Uniform mode consumes the generator as the code before the curriculum did, so a
    recipe's seed still lays out the same worlds."""
    cur = ScenarioCurriculum(NAMES)
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    drawn = [cur.draw(a) for _ in range(200)]
    assert drawn == [str(b.choice(NAMES)) for _ in range(200)]
    cur.record("doorway", 0, 50)              # outcomes do not move uniform draws
    np.testing.assert_allclose(cur.weights(), np.full(4, 0.25), atol=1e-15)


def test_success_average_follows_the_closed_form():
    """From the prior 0.5, k arrivals in a row leave 1 - 0.5 (1 - 1/h)^k, however they are
    batched; a batch of all failures the mirror image."""
    h = 50.0
    one, batch = ScenarioCurriculum(NAMES, "adaptive", horizon=h), \
        ScenarioCurriculum(NAMES, "adaptive", horizon=h)
    for _ in range(30):
        one.record("room", 1, 1)
    batch.record("room", 10, 10)
    batch.record("room", 20, 20)
    want = 1.0 - 0.5 * (1.0 - 1.0 / h) ** 30
    assert one.state()["room"] == pytest.approx(want, rel=1e-12)
    assert batch.state()["room"] == pytest.approx(want, rel=1e-12)
    batch.record("doorway", 0, 7)
    assert batch.state()["doorway"] == pytest.approx(0.5 * (1.0 - 1.0 / h) ** 7, rel=1e-12)
    assert batch.state()["random"] == 0.5                       # untouched: the prior


def test_adaptive_draws_failing_scenarios_more_often():
    """Weights are floor + 1 - success, normalised, and the draws follow them."""
    cur = ScenarioCurriculum(NAMES, "adaptive", floor=0.1, horizon=20)
    for name, rate in zip(NAMES, (1.0, 1.0, 0.2, 0.6), strict=True):
        for _ in range(400):                  # long enough to forget the prior
            cur.record(name, int(rate * 10), 10)
    s = np.array([cur.state()[n] for n in NAMES])
    np.testing.assert_allclose(s, [1.0, 1.0, 0.2, 0.6], atol=1e-6)
    w = np.array([0.1, 0.1, 0.9, 0.5])
    np.testing.assert_allclose(cur.weights(), w / w.sum(), atol=1e-6)
    rng = np.random.default_rng(0)
    n = 40000
    drawn = [cur.draw(rng) for _ in range(n)]
    freq = np.array([drawn.count(x) for x in NAMES]) / n
    # 4 binomial standard errors at n = 40000 are at most 0.01
    np.testing.assert_allclose(freq, w / w.sum(), atol=0.01)
    assert freq[2] > 5 * freq[0]


def test_bad_curriculum_settings_are_named():
    with pytest.raises(ValueError, match="uniform, adaptive"):
        ScenarioCurriculum(NAMES, "hardest")
    with pytest.raises(ValueError, match="floor"):
        ScenarioCurriculum(NAMES, "adaptive", floor=0.0)
    with pytest.raises(ValueError, match="horizon"):
        ScenarioCurriculum(NAMES, "adaptive", horizon=0.5)
    with pytest.raises(ValueError, match="arrivals"):
        ScenarioCurriculum(NAMES).record("room", 3, 2)
    with pytest.raises(ConfigError, match="env.curriculum"):
        from_dict({"env": {"curriculum": "hardest"}})
    with pytest.raises(ConfigError, match="env.curriculum_floor"):
        from_dict({"env": {"curriculum_floor": -1}})


def _tiny(tmp_path, mode):
    return from_dict({"seed": 3, "threads": 1, "output_dir": str(tmp_path),
                      "checkpoint_every": 2,
                      "env": {"worlds": 3, "max_robots": 3, "max_episode_s": 4.0,
                              "scenarios": ["random", "doorway"], "curriculum": mode,
                              "curriculum_horizon": 5,
                              "robots": {"random": [2, 3], "doorway": [2, 3]}},
                      "bc": {"robot_steps": 0},
                      "ppo": {"rollout_steps": 8, "minibatch": 16, "epochs": 1,
                              "critic_warmup_updates": 0}})


def test_environment_counts_outcomes_per_scenario(tmp_path):
    """Every ended robot-episode is counted once, under the scenario its world ran."""
    from giant_experiments.training.env import VecNavEnv

    env = VecNavEnv(_tiny(tmp_path, "adaptive"), seed=4)
    assert env.world_names == [sc.name for sc in env.world.scenarios]
    for _ in range(120):
        env.step(env.expert_actions())
        assert env.world_names == [sc.name for sc in env.world.scenarios]
    st = env.pop_stats()
    by = st.by_scenario
    assert sum(v[0] for v in by.values()) == st.arrived
    assert sum(v[1] for v in by.values()) == st.collided
    assert sum(v[2] for v in by.values()) == st.timeout
    assert st.episodes > 0
    moved = [n for n in ("random", "doorway") if n in by]
    assert any(env.curriculum.state()[n] != 0.5 for n in moved)


def test_training_writes_the_scenario_log_and_resume_keeps_it_whole(tmp_path):
    """scenario_log.csv: one row per scenario every checkpoint_every updates, each counting
    the episodes since the previous row; on resume no row is duplicated."""
    from giant_experiments.training.train import SCENARIO_FIELDS, SCENARIO_LOG, Trainer

    out = tmp_path / "run"
    cfg = _tiny(out, "adaptive")
    tr = Trainer(cfg, out, torch.device("cpu"))
    tr.run(max_updates=4, progress=False)
    tr2 = Trainer(cfg, out, torch.device("cpu"))
    from giant_experiments.training.checkpoint import load_checkpoint
    tr2.restore(load_checkpoint(out / "checkpoint.pt"))
    tr2.run(max_updates=1, progress=False)
    with (out / SCENARIO_LOG).open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == SCENARIO_FIELDS
    updates = [int(r["update"]) for r in rows]
    assert updates == [2, 2, 4, 4, 5, 5]
    for r in rows:
        assert r["scenario"] in ("random", "doorway")
        if int(r["episodes"]):
            s, c, t = (float(r[k]) for k in ("success", "collision", "timeout"))
            assert s + c + t == pytest.approx(1.0, abs=1e-3)
    # the weights are the curriculum's: floor + 1 - recent success, normalised
    for u in (2, 4, 5):
        pair = [r for r in rows if int(r["update"]) == u]
        w = [0.1 + 1.0 - float(r["recent_success"]) for r in pair]
        np.testing.assert_allclose([float(r["weight"]) for r in pair],
                                   np.array(w) / sum(w), atol=2e-4)

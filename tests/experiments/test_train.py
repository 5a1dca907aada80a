"""Training pipeline: reward terms, GAE, PPO updates, checkpoints and export (no long runs)."""


import numpy as np
import pytest

torch = pytest.importorskip("torch")

from giant_experiments.network import ActorCritic, as_tensors, export_onnx  # noqa: E402
from giant_experiments.training.checkpoint import CheckpointError, load_checkpoint, save_checkpoint  # noqa: E402
from giant_experiments.training.config import RewardConfig, from_dict  # noqa: E402
from giant_experiments.training.ppo import gae, ppo_update  # noqa: E402
from giant_experiments.training.reward import reward, social_distance  # noqa: E402
from giant_experiments.training.train import Trainer  # noqa: E402
from giant_local_nav.observation import ObservationConfig  # noqa: E402
from giant_local_nav.onnx_policy import OnnxPolicy  # noqa: E402

from giant_common.config import ConfigError  # noqa: E402

R = RewardConfig()


def tiny_config(tmp_path, variant="giant", **ppo):
    return from_dict({"seed": 3, "threads": 1, "output_dir": str(tmp_path), "variant": variant,
                      "env": {"worlds": 2, "max_robots": 4,
                              "robots": {n: [2, 4] for n in ("random", "circle", "plus",
                                                             "doorway", "room", "hallway")}},
                      "bc": {"robot_steps": 0},
                      "ppo": {"rollout_steps": 8, "minibatch": 16, "epochs": 2,
                              "critic_warmup_updates": 0, **ppo}})


def test_reward_terms():
    z = np.zeros(1, bool)
    t = np.array([[2.0, 0.0]])
    # Progress toward the shown target: 0.1 m closer -> 2.5 * 0.1.
    r = reward(R, z, z, np.array([[0.0, 0.0]]), np.array([[0.1, 0.0]]), t, np.array([np.inf]))
    assert r[0] == pytest.approx(0.25)
    # Moving away is penalised symmetrically; a moving target: the same target for both.
    r = reward(R, z, z, np.array([[1.0, 0.0]]), np.array([[0.9, 0.0]]), t, np.array([np.inf]))
    assert r[0] == pytest.approx(-0.25)
    # Social: 0.15 m from another robot's surface, PS 0.3 -> -0.25 * 0.5, plus no progress.
    p = np.array([[0.0, 0.0]])
    r = reward(R, z, z, p, p, t, np.array([0.15]))
    assert r[0] == pytest.approx(-0.125)
    assert reward(R, z, z, p, p, t, np.array([0.31]))[0] == 0.0
    # Terminal rewards replace the shaping terms.
    o = np.ones(1, bool)
    assert reward(R, o, z, p, p + 0.1, t, np.array([0.1]))[0] == 15.0
    assert reward(R, z, o, p, p + 0.1, t, np.array([0.1]))[0] == -25.0


def test_social_distance_surfaces():
    pos = np.array([[[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]]])
    present = np.array([[True, True, False]])
    d = social_distance(pos, present, 0.2)
    np.testing.assert_allclose(d[0, :2], [0.6, 0.6])


def test_gae_hand_computed_with_truncation():
    g, lam = 0.9, 0.5
    r = np.array([[1.0], [2.0], [3.0]])
    v = np.array([[0.5], [1.0], [1.5]])
    alive = np.ones((3, 1), bool)
    term = np.zeros((3, 1), bool)
    trunc = np.array([[False], [False], [True]])
    boot = np.array([[0.0], [0.0], [4.0]])
    adv, ret = gae(r, v, np.array([100.0]), alive, term, trunc, boot, g, lam)
    d2 = 3.0 + g * 4.0 - 1.5         # truncated: bootstrap from V(final obs), not 0
    d1 = 2.0 + g * 1.5 - 1.0
    d0 = 1.0 + g * 1.0 - 0.5
    a2, a1 = d2, d1 + g * lam * d2
    np.testing.assert_allclose(adv[:, 0], [d0 + g * lam * a1, a1, a2], rtol=1e-6)
    np.testing.assert_allclose(ret, adv + v, rtol=1e-6)
    # Terminal: no bootstrap at all; dead slots contribute nothing.
    adv_t, _ = gae(r, v, np.array([100.0]), alive, trunc, term, boot, g, lam)
    assert adv_t[2, 0] == pytest.approx(3.0 - 1.5)
    dead = alive.copy()
    dead[1] = False
    adv_d, _ = gae(r, v, np.array([0.0]), dead, term, trunc, boot, g, lam)
    assert adv_d[1, 0] == 0.0


def test_ppo_updates_lower_loss_and_stay_finite(tmp_path):
    tr = Trainer(tiny_config(tmp_path), tmp_path, torch.device("cpu"))
    ro = tr.collect(8)
    p = tr.cfg.ppo
    adv, ret = gae(ro.rewards, ro.values, ro.last_values, ro.alive, ro.terminal, ro.truncated,
                   ro.bootstrap, p.gamma, p.gae_lambda)
    data = ro.flat_alive(adv, ret)
    assert len(data["adv"]) > 20
    losses = [ppo_update(tr.model, tr.opt_actor, tr.opt_critic, data, p,
                         np.random.default_rng(0), tr.device)["critic_loss"] for _ in range(6)]
    assert losses[-1] < losses[0]
    assert all(torch.isfinite(q).all() for q in tr.model.parameters())


def test_resume_reproduces_next_update(tmp_path):
    a = Trainer(tiny_config(tmp_path / "a"), tmp_path / "a", torch.device("cpu"))
    a.step()
    a.save()
    a.step()
    b = Trainer(tiny_config(tmp_path / "b"), tmp_path / "b", torch.device("cpu"))
    b.restore(load_checkpoint(tmp_path / "a" / "checkpoint.pt"))
    b.step()
    for pa, pb in zip(a.model.parameters(), b.model.parameters(), strict=True):
        assert torch.equal(pa, pb)
    assert a.state["update"] == b.state["update"] == 2


def test_corrupt_checkpoint_is_refused(tmp_path):
    p = save_checkpoint(tmp_path / "c.pt", {"x": torch.ones(3)})
    assert torch.equal(load_checkpoint(p)["x"], torch.ones(3))
    raw = bytearray(p.read_bytes())
    raw[-5] ^= 0xFF
    p.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(p)
    p.write_bytes(bytes(raw[:40]))
    with pytest.raises(CheckpointError):
        load_checkpoint(p)


def test_exported_checkpoint_runs_in_onnx_policy(tmp_path):
    tr = Trainer(tiny_config(tmp_path), tmp_path, torch.device("cpu"))
    tr.step()
    onnx_path = export_onnx(tr.model, tmp_path / "giant.onnx")
    policy = OnnxPolicy(onnx_path, ObservationConfig.default(), "giant")
    obs = tr.env.obs
    with torch.no_grad():
        ref = tr.model.actor(as_tensors(obs)).numpy()
    np.testing.assert_allclose(policy(obs), ref, atol=1e-5)


def test_bad_config_is_a_clear_error():
    with pytest.raises(ConfigError, match=r"unknown parameter.*'env\.worldz'.*accepted.*"
                                          r"'env\.worlds'"):
        from_dict({"env": {"worldz": 3}})
    with pytest.raises(ConfigError, match=r"'ppo\.epochs' must be an integer >= 1, got 'many'"):
        from_dict({"ppo": {"epochs": "many"}})
    with pytest.raises(ConfigError, match=r"'variant' must be one of \['giant', .*'drl_nav'\]"):
        from_dict({"variant": "drl-nav"})
    with pytest.raises(ConfigError, match=r"'env\.robots\.circle' must be \[lo, hi\] with "
                                          r"1 <= lo <= hi, got \[5, 2\]"):
        from_dict({"env": {"robots": {"circle": [5, 2]}}})
    with pytest.raises(ConfigError, match=r"'env\.noise' must be true or false"):
        from_dict({"env": {"noise": "yes"}})
    # PyYAML reads 1.0e6 (no sign in the exponent) as a string: it is meant as a number
    assert from_dict({"ppo": {"robot_steps": "1.0e6"}}).ppo.robot_steps == 1e6
    assert isinstance(ActorCritic("no_gnn"), ActorCritic)


@pytest.mark.parametrize("expert", ["nh-orca", "nh-orca-safe", "potential_field"])
def test_experts_drive_the_training_worlds(tmp_path, expert):
    from giant_experiments.training.env import VecNavEnv

    cfg = tiny_config(tmp_path)
    cfg.bc.expert = expert
    env = VecNavEnv(cfg, seed=2)
    for _ in range(150):
        a = env.expert_actions()
        assert np.all(np.isfinite(a))
        assert np.all((a[:, 0] >= 0) & (a[:, 0] <= 1) & (np.abs(a[:, 1]) <= 1))
        env.step(a)
    rates = env.pop_stats().rates()
    assert rates["episodes"] >= 2 and rates["success"] >= 0.7


def test_safe_expert_is_nh_orca_behind_the_evaluation_safety_layer(tmp_path):
    """nh-orca-safe labels are what giant_eval --safety on commands for NH-ORCA on the same
    inputs (the evaluation's SafePolicy fed the worlds' noisy scans), step after step; the
    shield only slows, so while no recovery runs the turn rates are plain NH-ORCA's."""
    from giant_experiments.baselines import make_baseline
    from giant_experiments.training.env import VecNavEnv
    from giant_local_nav.policy_api import EpisodeContext
    from giant_local_nav.safety import SafePolicy

    cfg = tiny_config(tmp_path)
    cfg.env.worlds, cfg.env.max_robots = 1, 10
    cfg.env.scenarios, cfg.env.robots = ["room"], {"room": [10, 10]}
    cfg.bc.expert = "nh-orca-safe"
    env = VecNavEnv(cfg, seed=5)
    bw = env.world
    n = bw.scenarios[0].n
    ref = SafePolicy(make_baseline("nh-orca"))
    ref.reset(EpisodeContext.from_params(bw.scenarios[0].geometry, n, bw.params, seed=1))
    plain = make_baseline("nh-orca")
    plain.reset(EpisodeContext.from_params(bw.scenarios[0].geometry, n, env.sp))
    scale = np.array([bw.params.robot.v_max, bw.params.robot.w_max])
    acted = 0
    for _ in range(600):                      # one 60 s training episode
        step = env.expert_input(0)
        every = env.expert_actions()          # once per step, as DAgger asks (it is stateful)
        np.testing.assert_allclose(every[:n] * scale, np.asarray(ref.act(step)), atol=1e-12)
        free = np.asarray(plain.act(step))
        layer = env.experts[0].layer
        if not layer.recovery.active(np.arange(n)).any():
            np.testing.assert_allclose(every[:n, 1] * scale[1], free[:, 1], atol=1e-12)
            assert np.all(every[:n, 0] * scale[0] <= free[:, 0] + 1e-12)
        acted = int(layer.shielded.sum() + layer.recovery.started.sum())
        env.step(every)
        if bw.steps[0] == 0:                  # world 0 restarted: the episode is over
            break
    assert acted > 0                          # the layer slowed or took over some robot


def test_dagger_replay_buffer_aggregates(tmp_path):
    from giant_experiments.training.ppo import ReplayBuffer

    obs = {"a": np.arange(6, dtype=np.float32).reshape(3, 2)}
    buf = ReplayBuffer(4, obs, np.zeros((3, 2), np.float32))
    buf.add(obs, np.ones((3, 2), np.float32))
    buf.add({"a": np.full((3, 2), 9.0, np.float32)}, np.full((3, 2), 2.0, np.float32))
    assert buf.size == 4 and buf.head == 2
    assert sorted(buf.obs["a"][:, 0].tolist()) == [4.0, 9.0, 9.0, 9.0]
    o, y = buf.sample(50, np.random.default_rng(0))
    assert o["a"].shape == (50, 2) and set(y[:, 0].tolist()) <= {1.0, 2.0}
    cfg = tiny_config(tmp_path)
    cfg.bc.robot_steps, cfg.bc.buffer_size, cfg.bc.rollout_steps = 200, 1000, 4
    tr = Trainer(cfg, tmp_path, torch.device("cpu"))
    row = tr.step()
    assert row["stage"] == "bc" and np.isfinite(row["bc_loss"]) and tr.bc_buffer.size > 0


def test_ctrl_c_saves_a_checkpoint_and_resume_continues(tmp_path):
    import signal
    import subprocess
    import time

    from rosutil import executable

    out = tmp_path / "run"
    args = [executable("giant_train"), "--output-dir", str(out), "--no-progress",
            "--set", "env.worlds=2", "--set", "env.max_robots=4", "--set", "bc.robot_steps=0",
            "--set", "ppo.rollout_steps=4", "--set", "ppo.minibatch=16", "--set",
            "ppo.epochs=1", "--set", "ppo.robot_steps=1e9", "--set", "threads=1"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / "train_log.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not log.exists() or len(log.read_text().splitlines())
                                           < 3):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    state = load_checkpoint(out / "checkpoint.pt")["state"]
    assert state["update"] >= 2
    r = subprocess.run(args + ["--resume", "--max-updates", "1"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert load_checkpoint(out / "checkpoint.pt")["state"]["update"] == state["update"] + 1


def test_trim_log_drops_rows_past_the_checkpoint_and_a_torn_line(tmp_path) -> None:
    from giant_experiments.training.train import CSV_FIELDS, trim_log

    log = tmp_path / "train_log.csv"
    header = ",".join(CSV_FIELDS) + "\n"
    rows = [",".join([str(u), "ppo"] + ["1"] * (len(CSV_FIELDS) - 2)) + "\n" for u in range(1, 6)]
    log.write_text(header + "".join(rows) + "6,ppo,12")          # killed mid-write
    trim_log(log, 3)
    assert log.read_text() == header + "".join(rows[:3])
    trim_log(log, 10)                                            # nothing to drop: unchanged
    assert log.read_text() == header + "".join(rows[:3])


def test_update_flop_count_is_per_sample_and_sees_the_gnn() -> None:
    """giant_bench train's FLOP figure (the arithmetic behind the throughput target)."""
    from giant_bringup.bench.train import update_flops_per_sample
    from giant_experiments.network import example_inputs

    obs_cfg = ObservationConfig.default()
    full = ActorCritic("giant", obs_cfg)
    small = update_flops_per_sample(full, example_inputs(obs_cfg, "giant", 8, 16))
    large = update_flops_per_sample(full, example_inputs(obs_cfg, "giant", 32, 16))
    assert small == pytest.approx(large, rel=1e-9)
    no_gnn = ActorCritic("no_gnn", obs_cfg)
    assert update_flops_per_sample(no_gnn, example_inputs(obs_cfg, "no_gnn", 8)) < small
    # Lower bound by hand: the two trunk layers of actor and critic alone, forward (2 in out)
    # plus backward (grad input and grad weight, 4 in out) = 6 in out per layer.
    trunk = sum(6 * m.in_features * m.out_features for net in (full.actor, full.critic)
                for m in net.backbone.trunk if isinstance(m, torch.nn.Linear))
    assert small > trunk


def test_resume_continues_with_the_checkpoints_config(tmp_path, capsys) -> None:
    """``--resume`` without the original ``--set``s keeps them; new ``--set``s apply on top."""
    from giant_experiments.training.train import main

    out = tmp_path / "run"
    first = ["--output-dir", str(out), "--no-progress", "--max-updates", "1",
             "--set", "env.worlds=2", "--set", "env.max_robots=4", "--set", "bc.robot_steps=0",
             "--set", "ppo.rollout_steps=4", "--set", "ppo.minibatch=16", "--set",
             "ppo.epochs=1", "--set", "ppo.robot_steps=123456", "--set", "threads=1"]
    assert main(first) == 0
    ck = out / "checkpoint.pt"
    assert main(["--output-dir", str(out), "--resume", "--no-progress", "--max-updates", "1"]) == 0
    cfg = load_checkpoint(ck)["config"]
    assert load_checkpoint(ck)["state"]["update"] == 2
    assert (cfg["env"]["worlds"], cfg["env"]["max_robots"], cfg["ppo"]["robot_steps"]) == \
        (2, 4, 123456)
    assert main(["--output-dir", str(out), "--resume", "--no-progress", "--max-updates", "1",
                 "--set", "ppo.robot_steps=777"]) == 0
    cfg = load_checkpoint(ck)["config"]
    assert cfg["ppo"]["robot_steps"] == 777 and cfg["env"]["worlds"] == 2
    capsys.readouterr()
    assert main(["--output-dir", str(out), "--resume", "--config", "x.yaml"]) == 2
    assert "--config cannot be combined with --resume" in capsys.readouterr().err
    assert main(["--output-dir", str(out), "--resume", "--variant", "no_gnn"]) == 2
    assert "does not match the checkpoint's variant 'giant'" in capsys.readouterr().err
    assert main(["--output-dir", str(out), "--resume", "--set", "ppo.nope=1"]) == 2
    assert "ppo.nope" in capsys.readouterr().err


def test_export_only_works_for_a_checkpoint_copied_without_its_log(tmp_path) -> None:
    from giant_experiments.training.train import main

    out = tmp_path / "run"
    assert main(["--output-dir", str(out), "--no-progress", "--max-updates", "1",
                 "--set", "env.worlds=2", "--set", "env.max_robots=4", "--set",
                 "bc.robot_steps=0", "--set", "ppo.rollout_steps=4", "--set",
                 "ppo.minibatch=16", "--set", "ppo.epochs=1", "--set", "threads=1"]) == 0
    alone = tmp_path / "copy"
    alone.mkdir()
    (alone / "checkpoint.pt").write_bytes((out / "checkpoint.pt").read_bytes())
    assert main(["--output-dir", str(alone), "--export-only", str(tmp_path / "export")]) == 0
    assert (tmp_path / "export" / "giant.onnx").stat().st_size > 0
    assert (tmp_path / "export" / "giant.md").exists()


def test_matmul_bound_records_every_product_of_the_update() -> None:
    """The products ``giant_bench train`` times for its bound are exactly the update's FLOPs:
    a convolution as its im2col products, linear layers and attention as they run."""
    from giant_bringup.bench.matmul_bound import Product, matmul_bound, update_products
    from giant_bringup.bench.train import update_flops_per_sample
    from giant_experiments.network import example_inputs

    obs_cfg = ObservationConfig.default()
    model = ActorCritic("giant", obs_cfg)
    obs = example_inputs(obs_cfg, "giant", 8, 16)
    products = update_products(model, obs)
    total = sum(count * p.flops for p, count in products.items())
    assert total == pytest.approx(8 * update_flops_per_sample(model, obs), rel=1e-12)
    # the temporal encoder's first convolution, by hand: 3 frames x 5 taps -> 32 channels at
    # 60 output positions per sample (an im2col product in training); forward, then the
    # weight gradient (its input is data, so no input gradient)
    positions = 8 * ((obs_cfg.beams - 1) // 2 + 1)
    assert products[Product(positions, 3 * 5, 32)] == 2          # actor and critic
    assert products[Product(32, positions, 3 * 5)] == 2
    # the second convolutions (32 -> 32 channels, 3 taps, 30 positions) stay convolutions:
    # forward, input gradient, weight gradient, in all four encoders
    half = positions // 2
    assert products[Product(half, 32 * 3, 32)] == 4
    assert products[Product(half, 32, 32 * 3)] == 4
    assert products[Product(32 * 3, half, 32)] == 4
    bound = matmul_bound(model, obs, epochs=10, repeats=1)
    assert bound["minibatch"] == 8 and bound["products"] == sum(products.values())
    for kind in ("bf16", "fp32", "best"):
        assert np.isfinite(bound[f"{kind}_robot_steps_per_s"])
        assert bound[f"{kind}_robot_steps_per_s"] > 0


def test_collection_runs_the_policy_on_acting_slots_only(tmp_path):
    """Worlds hold fewer robots than slots and finished robots wait for their world to
    restart: the policy sees exactly the alive slots, each with its own observation, and
    the others keep zero actions, log-probabilities and values."""
    tr = Trainer(tiny_config(tmp_path), tmp_path, torch.device("cpu"))
    calls = []
    inner = tr.policy

    def spy(obs):
        calls.append({k: v.copy() for k, v in obs.items()})
        return inner(obs)

    tr.policy = spy
    ro = tr.collect(8)
    assert len(calls) == 8
    assert 0 < ro.alive.sum() < ro.alive.size                     # some slots idle
    for t, obs in enumerate(calls):
        idx = np.flatnonzero(ro.alive[t])
        assert len(obs["scans"]) == len(idx)
        np.testing.assert_array_equal(obs["scans"], ro.obs["scans"][t, idx])
    idle = ~ro.alive
    assert not ro.actions[idle].any() and not ro.logp[idle].any() and not ro.values[idle].any()
    assert np.all(ro.logp[ro.alive] != 0.0)


@pytest.mark.parametrize("variant", ["giant", "no_gnn", "drl_nav"])
def test_every_variant_is_a_task_of_the_one_environment_and_trainer(tmp_path, variant):
    """GIANT and DRL-Nav differ only in their task: the same ``VecNavEnv`` and ``Trainer``
    run both, with the task's sensor, inputs, network and model name."""
    from giant_experiments.training.env import VecNavEnv
    from giant_experiments.training.tasks import DrlNavTask, GiantTask, Task

    tr = Trainer(tiny_config(tmp_path, variant), tmp_path, torch.device("cpu"))
    task = tr.env.task
    assert type(tr.env) is VecNavEnv and isinstance(task, Task)
    assert isinstance(task, DrlNavTask if variant == "drl_nav" else GiantTask)
    assert task.variant == variant and tr.model.variant == variant
    assert tr.model.obs_cfg == task.obs_cfg
    shapes = task.obs_cfg.input_shapes(variant)
    assert list(tr.env.obs) == list(shapes)
    for name, shape in shapes.items():       # "batch" and "neighbours" are free dimensions
        got = tr.env.obs[name].shape
        assert len(got) == len(shape), name
        assert all(g == w for g, w in zip(got, shape, strict=True) if isinstance(w, int)), name
    beams = 512 if variant == "drl_nav" else 120
    assert tr.env.world.params.lidar.beams == task.obs_cfg.beams == beams
    assert task.model_file == {"giant": "giant.onnx", "no_gnn": "giant_no_gnn.onnx",
                               "drl_nav": "drl_nav.onnx"}[variant]
    assert ("DRL-Nav (config/drl_nav.yaml, as trained)" in task.card_sections()) == \
        (variant == "drl_nav")
    row = tr.step()
    assert row["stage"] == "ppo" and np.isfinite(row["actor_loss"])


def test_a_task_is_what_the_environment_asks_for(tmp_path):
    """A task provides the sensor, the observation, the reward, the model and its name; the
    environment feeds it the noisy perception and the true transition, and zeroes the reward
    of idle slots. A task lacking a member is refused, naming it."""
    from dataclasses import replace

    from giant_common.robot import shared_params
    from giant_experiments.training.env import VecNavEnv
    from giant_experiments.training.tasks import GiantTask, Perception, Transition

    cfg = tiny_config(tmp_path)
    seen = []

    class Constant(GiantTask):
        """GIANT's inputs, reward 1 per step, for a 90-beam LiDAR."""

        def world_params(self, params):
            return replace(params, lidar=replace(params.lidar, beams=self.obs_cfg.beams))

        def observation(self, p):
            assert isinstance(p, Perception)
            seen.append(p)
            return super().observation(p)

        def reward(self, step):
            assert isinstance(step, Transition)
            return np.ones(step.arrived.shape, np.float32)

    obs_cfg = replace(ObservationConfig.default(), beams=90)
    task = Constant("giant", cfg.reward, shared_params(), obs_cfg)
    tr = Trainer(cfg, tmp_path, torch.device("cpu"), task=task)
    assert tr.env.task is task and tr.env.world.params.lidar.beams == 90
    assert tr.env.obs["scans"].shape[1:] == (obs_cfg.frames, 90)
    p = seen[-1]
    assert p.frames.shape == (cfg.env.worlds * cfg.env.max_robots, obs_cfg.frames, 90)
    assert p.positions.shape == (cfg.env.worlds, cfg.env.max_robots, 2)
    ro = tr.collect(6)
    np.testing.assert_array_equal(ro.rewards, ro.alive.astype(np.float32))
    assert 0 < ro.alive.sum() < ro.alive.size

    class NoReward:
        variant, obs_cfg, model_file = "giant", ObservationConfig.default(), "x"

        def world_params(self, params): ...
        def observation(self, p): ...
        def build_model(self): ...
        def card_sections(self): ...

    with pytest.raises(TypeError, match=r"NoReward is not a training task.*\['reward'\]"):
        VecNavEnv(cfg, task=NoReward())


def test_checkpoint_of_classes_under_their_old_module_names_loads(tmp_path, monkeypatch):
    """A checkpoint written before the package split pickled its classes under
    ``giant_local_nav.training``; it loads with the same values into today's classes."""
    import sys
    import types

    from giant_experiments.training.config import RewardConfig

    old = types.ModuleType("giant_local_nav.training.config")

    class Legacy:
        pass

    Legacy.__name__ = Legacy.__qualname__ = "RewardConfig"
    Legacy.__module__ = old.__name__
    old.RewardConfig = Legacy
    monkeypatch.setitem(sys.modules, old.__name__, old)
    obj = Legacy()
    obj.__dict__.update(goal=7.0, collision=-3.0, social=-0.5, personal_space=0.2, progress=1.5)
    path = save_checkpoint(tmp_path / "old.pt", {"reward": obj})
    monkeypatch.delitem(sys.modules, old.__name__)
    got = load_checkpoint(path)["reward"]
    assert type(got) is RewardConfig
    assert got == RewardConfig(goal=7.0, collision=-3.0, social=-0.5, personal_space=0.2,
                               progress=1.5)


def test_lidar_neighbours_are_the_robots_the_beams_hit(tmp_path):
    """env.neighbours: lidar keeps in each robot's graph only the robots its own beams return
    from now (what its tracker would report), within the graph's range; range keeps all."""
    from giant_experiments.training.env import VecNavEnv
    from giant_local_nav.observation import disc_closest_points

    counts = {}
    for mode in ("range", "lidar"):
        cfg = tiny_config(tmp_path)
        cfg.env.worlds, cfg.env.max_robots, cfg.env.noise = 1, 10, False
        cfg.env.scenarios, cfg.env.robots = ["doorway"], {"doorway": [10, 10]}
        cfg.env.neighbours = mode
        env = VecNavEnv(cfg, seed=6)
        bw, k_max, rng_max = env.world, env.obs_cfg.max_neighbours, env.obs_cfg.neighbour_range
        counts[mode] = []
        for _ in range(80):
            obs = env.step(env.expert_actions()).obs
            pos = bw.poses[0, :, :2]
            closest = disc_closest_points(pos[None, :], pos[:, None], bw.params.robot.radius)
            near = np.hypot(*(closest - pos[:, None]).transpose(2, 0, 1)) <= rng_max
            np.fill_diagonal(near, False)
            if mode == "lidar":
                near &= bw.scan(robot_hits=True)[1][0] > 0
            want = np.minimum(near.sum(axis=1), k_max)
            np.testing.assert_array_equal(obs["mask"][:10].sum(axis=1), want)
            counts[mode].append(want)
    lidar, full = np.array(counts["lidar"]), np.array(counts["range"])
    assert lidar.sum() < full.sum()           # walls and other robots hide some


def test_static_reward_term():
    """r_static (ours, off in the paper's reward): like r_social, for the nearest wall."""
    z = np.zeros(1, bool)
    p, t = np.array([[0.0, 0.0]]), np.array([[2.0, 0.0]])
    far = np.array([np.inf])
    cfg = RewardConfig(static=-0.25, static_margin=0.15)
    assert reward(cfg, z, z, p, p, t, far, np.array([0.05]))[0] == pytest.approx(-0.25 * 2 / 3)
    assert reward(cfg, z, z, p, p, t, far, np.array([0.2]))[0] == 0.0
    assert reward(R, z, z, p, p, t, far, np.array([0.05]))[0] == 0.0     # the paper's: none
    # terminal rewards replace it, as they replace r_social
    assert reward(cfg, np.ones(1, bool), z, p, p, t, far, np.array([0.0]))[0] == R.goal


def test_static_clearance_is_the_geometry_clearance(tmp_path):
    """BatchWorld.static_clearance = giant_common.geometry.clearance - radius, per world."""
    from giant_common.geometry import clearance
    from giant_sim.batch import BatchWorld
    from giant_sim.scenarios import load_scenario

    scs = [load_scenario(n, agents=6, seed=2) for n in ("doorway", "random", "room")]
    b = BatchWorld(scs)
    rng = np.random.default_rng(4)
    for _ in range(20):
        b.step(np.stack([rng.uniform(0, 1, (3, 6)), rng.uniform(-1, 1, (3, 6))], axis=-1))
    gap = b.static_clearance()
    for k, sc in enumerate(scs):
        want = clearance(b.poses[k, :sc.n, :2], sc.geometry) - b.radius[k, :sc.n]
        np.testing.assert_allclose(gap[k, :sc.n], want, atol=1e-9)
    assert np.isfinite(gap[:, :6]).all() and gap.min() < 1.0


def test_static_reward_reaches_the_robots_near_walls(tmp_path):
    """With reward.static set, a robot closer than the margin to a wall gets the term (the
    environment passes each robot's clearance); without it, the reward is the paper's."""
    from giant_experiments.training.env import VecNavEnv

    totals = {}
    for w in (0.0, -5.0):
        cfg = tiny_config(tmp_path)
        cfg.env.noise = False
        cfg.env.scenarios, cfg.env.robots = ["doorway"], {"doorway": [4, 4]}
        cfg.reward.static, cfg.reward.static_margin = w, 0.5
        env = VecNavEnv(cfg, seed=8)
        near, total = 0, 0.0
        for _ in range(60):
            gap = env.world.static_clearance().reshape(-1)
            alive = env.alive.copy()
            st = env.step(env.expert_actions())
            total += float(st.reward.sum())
            near += int((alive & (gap < 0.5)).sum())
        totals[w] = total
        assert near > 0
    assert totals[-5.0] < totals[0.0]

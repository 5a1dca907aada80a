"""The DRL-Nav baseline: its observation, reward, network, training variant and policy.

Fast tests run with an untrained network exported to a temporary ONNX file. The driving
tests (head-on, open world) need the trained, shipped ``models/drl_nav.onnx`` and skip,
saying so, only when that file is absent.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from giant_common.geometry import StaticGeometry  # noqa: E402
from giant_common.robot import LidarParams, shared_params  # noqa: E402
from giant_experiments.baselines.drl_nav import (  # noqa: E402
    MODEL_FILE,
    DrlNavPolicy,
    drl_nav_layout,
    load_drl_nav_config,
)
from giant_experiments.drl_nav_network import DrlNavActorCritic  # noqa: E402
from giant_experiments.evaluation.harness import EpisodeSpec, run_episode  # noqa: E402
from giant_experiments.evaluation.methods import make_policy  # noqa: E402
from giant_experiments.network import ActorCritic, as_tensors, example_inputs, export_onnx  # noqa: E402
from giant_experiments.training.config import from_dict  # noqa: E402
from giant_experiments.training.env import VecNavEnv  # noqa: E402
from giant_experiments.training.ppo import gae, ppo_update  # noqa: E402
from giant_experiments.training.reward import drl_nav_reward  # noqa: E402
from giant_experiments.training.train import Trainer, main  # noqa: E402
from giant_local_nav.models import ModelError  # noqa: E402
from giant_local_nav.onnx_policy import OnnxPolicy  # noqa: E402
from giant_local_nav.policy_api import (  # noqa: E402
    EpisodeContext,
    StepInput,
    params_for,
    running_targets,
    straight_paths,
)
from giant_sim.lidar import beam_angles  # noqa: E402
from giant_sim.scenarios import Scenario  # noqa: E402
from giant_sim.world import ARRIVED, World  # noqa: E402

from giant_common.config import ConfigError  # noqa: E402
from giant_local_nav import models  # noqa: E402

CFG = load_drl_nav_config()
LAYOUT = drl_nav_layout(CFG)
R = CFG.reward
SCENARIOS = ("random", "circle", "plus", "doorway", "room", "hallway")


def tiny_config(tmp_path, noise: bool = True, **ppo):
    return from_dict({"seed": 3, "threads": 1, "variant": "drl_nav", "output_dir": str(tmp_path),
                      "env": {"worlds": 2, "max_robots": 4, "noise": noise,
                              "robots": {n: [2, 4] for n in SCENARIOS}},
                      "bc": {"robot_steps": 0},
                      "ppo": {"rollout_steps": 8, "minibatch": 16, "epochs": 2,
                              "critic_warmup_updates": 0, **ppo}})


@pytest.fixture(scope="module")
def untrained(tmp_path_factory):
    """(torch actor-critic, exported ONNX path) of an untrained DRL-Nav network."""
    torch.manual_seed(0)
    model = DrlNavActorCritic(LAYOUT, CFG.network)
    return model, export_onnx(model, tmp_path_factory.mktemp("drl") / MODEL_FILE)


def wall_scenario() -> Scenario:
    """One robot at the origin facing +x, a wall 2 m ahead (x = 2, y in [-4, 4])."""
    geom = StaticGeometry(bounds=(-5, -5, 5, 5))
    geom.add_segments(np.array([[2.0, -4.0, 2.0, 4.0]]))
    return Scenario("wall", geom, np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 3.0]]))


def wall_ranges(distance: float) -> np.ndarray:
    """Analytic normalised ranges of the paper's LiDAR to a wall ``distance`` ahead."""
    a = beam_angles(LAYOUT.lidar)
    c = np.cos(a)
    r = np.divide(distance, c, out=np.full_like(a, np.inf), where=c > 1e-9)
    return np.minimum(r, LAYOUT.range_max) / LAYOUT.range_max


# --------------------------------------------------------------------------- configuration


def test_config_is_the_papers_and_checked(tmp_path):
    o, n = CFG.observation, CFG.network
    assert (o.beams, o.fov_deg, o.range_max, o.frames) == (512, 180.0, 4.0, 3)
    assert (n.conv1_channels, n.conv1_kernel, n.conv1_stride) == (32, 5, 2)
    assert (n.conv2_channels, n.conv2_kernel, n.conv2_stride) == (32, 3, 2)
    assert (n.scan_features, n.hidden) == (256, 128)
    assert (R.goal, R.collision, R.progress, R.rotation, R.rotation_threshold) == \
        (15.0, -15.0, 2.5, -0.1, 0.7)
    assert LAYOUT.horizon == shared_params().episode.path_horizon
    import yaml

    from giant_common.config import config_dir

    doc = yaml.safe_load((config_dir() / "drl_nav.yaml").read_text())
    doc["/**"]["ros__parameters"]["reward"]["rotation_treshold"] = 0.7
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="rotation_treshold"):
        load_drl_nav_config(bad)
    del doc["/**"]["ros__parameters"]["reward"]["rotation_treshold"]
    doc["/**"]["ros__parameters"]["observation"]["beams"] = 4
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="beams"):
        load_drl_nav_config(bad)
    with pytest.raises(ConfigError, match="variant 'drl_nav'"):
        LAYOUT.input_shapes("giant")


# --------------------------------------------------------------------------- observation


def test_training_observation_sees_the_wall_and_stacks_frames(tmp_path):
    env = VecNavEnv(tiny_config(tmp_path, noise=False), seed=1)
    assert env.world.params.lidar.beams == 512 and env.world.params.lidar.fov_deg == 180.0
    shapes = {k: v.shape for k, v in env.obs.items()}
    assert shapes == {"scans": (8, 3, 512), "goal": (8, 3), "velocity": (8, 2)}
    env.world.reset_world(0, wall_scenario())
    env._plan_world(0)
    slots = np.arange(env.N)
    env.history.reset(slots)
    obs = env._observe(np.array([0]))
    # The first scan fills every frame: a still world, no jump from zeros.
    for f in range(3):
        np.testing.assert_allclose(obs["scans"][0, f], wall_ranges(2.0), atol=1e-6)
    assert obs["scans"][0, -1, 256] == pytest.approx(0.5, abs=1e-4)   # straight ahead: 2 m
    # Local goal: the running target on the A* path (not the final goal), polar, robot frame.
    path = env.paths[0, 0, :env.path_len[0, 0]]
    target = path[min(int(np.argmin(np.linalg.norm(path, axis=1))) + LAYOUT.horizon,
                      len(path) - 1)]
    assert np.linalg.norm(target - [1.0, 3.0]) > 0.5
    r, th = float(np.hypot(*target)), math.atan2(target[1], target[0])
    np.testing.assert_allclose(obs["goal"][0], [r / 4.0, math.cos(th), math.sin(th)], atol=1e-6)
    # Drive straight at 1 m/s: 0.1 m per step; the newest frame is last, the oldest first.
    act = np.zeros((env.W * env.N, 2))
    act[0] = [1.0, 0.0]
    env.step(act)
    s = env.step(act)
    frames = s.obs["scans"][0]
    for f, d in enumerate((2.0, 1.9, 1.8)):
        np.testing.assert_allclose(frames[f], wall_ranges(d), atol=1e-6)
    np.testing.assert_allclose(s.obs["velocity"][0], [1.0, 0.0])


def test_evaluation_gets_the_same_sensor_and_observation(untrained):
    _, path = untrained
    policy = DrlNavPolicy(path)
    params = params_for(policy, shared_params())
    assert params.lidar == LidarParams(512, 180.0, 4.0, shared_params().lidar.range_min, 3)
    sc = wall_scenario()
    world = World(sc, noise=False, params=params)
    policy.reset(EpisodeContext.from_params(sc.geometry, 1, params))
    paths = straight_paths(sc.starts, sc.goals)
    ob = world.observe()
    step = StepInput(ob.scans, ob.poses, ob.velocities, world.goals, paths,
                     running_targets(paths, ob.poses[:, :2], LAYOUT.horizon),
                     [np.zeros((0, 4))], world.active.copy())
    cmd = policy.act(step)
    assert not policy.stats["resampled"]
    np.testing.assert_allclose(policy.history.frames[0] / 4.0, np.tile(wall_ranges(2.0), (3, 1)),
                               atol=1e-6)
    assert cmd.shape == (1, 2) and np.all(np.isfinite(cmd))
    # Another LiDAR (GIANT's 360-degree, 120 beams, 3.5 m) is resampled: the wall stays 2 m
    # straight ahead; the policy says it resampled.
    giant = World(sc, noise=False)
    policy.reset(EpisodeContext.from_params(sc.geometry, 1))
    step.scans = giant.observe().scans
    policy.act(step)
    assert policy.stats["resampled"]
    centre = policy.history.frames[0, -1, 250:262]
    np.testing.assert_allclose(centre, 2.0, rtol=2e-3)


# --------------------------------------------------------------------------- reward


def test_reward_terms():
    z, o = np.zeros(1, bool), np.ones(1, bool)
    t = np.array([[2.0, 0.0]])
    p0, p1 = np.array([[0.0, 0.0]]), np.array([[0.1, 0.0]])
    w0 = np.zeros(1)
    # Progress toward the local goal: 0.1 m closer -> 2.5 * 0.1; away is symmetric.
    assert drl_nav_reward(R, z, z, p0, p1, t, w0)[0] == pytest.approx(0.25)
    assert drl_nav_reward(R, z, z, p1, p0, t, w0)[0] == pytest.approx(-0.25)
    # Arrival replaces progress; collision adds to it (the paper's r = r_g + r_c + r_w).
    assert drl_nav_reward(R, o, z, p0, p1, t, w0)[0] == pytest.approx(15.0)
    assert drl_nav_reward(R, z, o, p0, p1, t, w0)[0] == pytest.approx(-15.0 + 0.25)
    # |w| penalty only above 0.7 rad/s, either direction, on top of the other terms.
    w = np.array([0.7, 0.71, -0.9, 1.0])
    r = drl_nav_reward(R, np.zeros(4, bool), np.zeros(4, bool), p0.repeat(4, 0),
                       p0.repeat(4, 0), t, w)
    np.testing.assert_allclose(r, [0.0, -0.071, -0.09, -0.1], rtol=1e-6)
    assert drl_nav_reward(R, o, z, p0, p1, t, np.array([1.0]))[0] == pytest.approx(14.9)


def test_environment_rewards_the_executed_turn_rate(tmp_path):
    env = VecNavEnv(tiny_config(tmp_path, noise=False), seed=1)
    for w, want in ((1.0, -0.1), (-0.8, -0.08), (0.7, 0.0)):
        env.world.reset_world(0, wall_scenario())
        env._plan_world(0)
        env.history.reset(np.arange(env.N))
        env._observe(np.array([0]))
        act = np.zeros((env.W * env.N, 2))
        act[0] = [0.0, w]                        # turn in place: no progress
        assert env.step(act).reward[0] == pytest.approx(want, abs=1e-6)


# --------------------------------------------------------------------------- network, PPO, ONNX


def test_network_has_the_papers_shape_and_ppo_keeps_it_finite(tmp_path):
    tr = Trainer(tiny_config(tmp_path), tmp_path, torch.device("cpu"))
    assert isinstance(tr.model, DrlNavActorCritic)
    bb = tr.model.actor.backbone
    c1, c2 = bb.conv[0], bb.conv[2]
    assert (tuple(c1.weight.shape), c1.stride) == ((32, 3, 5), (2,))
    assert (tuple(c2.weight.shape), c2.stride) == ((32, 32, 3), (2,))
    assert tuple(bb.scan_fc[0].weight.shape) == (256, 32 * 128)     # 512 -> 255 -> 128
    assert tuple(bb.fc[0].weight.shape) == (128, 256 + 3 + 2)
    assert tuple(tr.model.actor.head.weight.shape) == (2, 128)
    assert tuple(tr.model.critic.head.weight.shape) == (1, 128)
    before = [q.detach().clone() for q in tr.model.parameters()]
    p = tr.cfg.ppo
    for _ in range(2):
        ro = tr.collect(p.rollout_steps)
        adv, ret = gae(ro.rewards, ro.values, ro.last_values, ro.alive, ro.terminal,
                       ro.truncated, ro.bootstrap, p.gamma, p.gae_lambda)
        stats = ppo_update(tr.model, tr.opt_actor, tr.opt_critic, ro.flat_alive(adv, ret), p,
                           np.random.default_rng(0), tr.device)
        assert all(np.isfinite(v) for v in stats.values())
    after = list(tr.model.parameters())
    assert all(torch.isfinite(q).all() for q in after)
    assert any(not torch.equal(a, b) for a, b in zip(after, before, strict=True))


def test_onnx_export_matches_torch(untrained, tmp_path):
    model, path = untrained
    onnx_policy = OnnxPolicy(path, LAYOUT, "drl_nav")
    assert onnx_policy.metadata["giant.variant"] == "drl_nav"
    assert onnx_policy.metadata["giant.beams"] == "512"
    env = VecNavEnv(tiny_config(tmp_path), seed=4)
    for obs in (env.obs, {k: v.numpy() for k, v in example_inputs(LAYOUT, "drl_nav", 1).items()},
                {k: v.numpy() for k, v in example_inputs(LAYOUT, "drl_nav", 37, seed=2).items()}):
        with torch.no_grad():
            ref = model.actor(as_tensors(obs)).numpy()
        assert np.abs(onnx_policy(obs) - ref).max() <= 1e-5


def test_missing_corrupt_or_wrong_model_is_a_model_error(tmp_path, monkeypatch):
    with pytest.raises(ModelError, match=r"not found.*scans \(batch, 3, 512\)"):
        DrlNavPolicy(tmp_path / "nope.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x08\x01garbage" * 50)
    with pytest.raises(ModelError, match=r"not a readable ONNX model.*velocity \(batch, 2\)"):
        DrlNavPolicy(bad)
    giant = export_onnx(ActorCritic("no_gnn"), tmp_path / "giant.onnx")
    with pytest.raises(ModelError, match=r"input names: missing \[\], unexpected \['path'\]"):
        DrlNavPolicy(giant)
    monkeypatch.setattr(models, "model_dirs", lambda: [tmp_path / "none"])
    with pytest.raises(ModelError, match=r"DRL-Nav: drl_nav\.onnx not found"):
        DrlNavPolicy()


def test_unusable_input_stops_only_that_robot(untrained):
    policy = DrlNavPolicy(untrained[1])
    with pytest.raises(RuntimeError, match="before reset"):
        policy.act(None)
    sc = Scenario("two", StaticGeometry(bounds=(-5, -5, 5, 5)),
                  np.array([[-3.0, 0.0, 0.0], [3.0, 1.5, math.pi]]),
                  np.array([[3.0, 0.0], [-3.0, 1.5]]))
    params = params_for(policy)
    policy.reset(EpisodeContext.from_params(sc.geometry, 2, params))
    paths = straight_paths(sc.starts, sc.goals)
    scans = np.full((2, 512), 4.0)
    scans[1, :10] = np.nan                                   # NaN beams read "no return"
    step = StepInput(scans, sc.starts.copy(), np.zeros((2, 2)), sc.goals, paths,
                     running_targets(paths, sc.starts[:, :2], 5), [np.zeros((0, 4))] * 2,
                     np.array([True, True]))
    assert np.all(np.isfinite(policy.act(step)))
    step.poses[0, 0] = np.nan                                # lost localisation
    c = policy.act(step)
    assert c[0].tolist() == [0.0, 0.0] and c[1, 0] > 0.0
    step.active[:] = False
    assert policy.act(step).tolist() == [[0.0, 0.0], [0.0, 0.0]]


# --------------------------------------------------------------------------- pipeline


def test_giant_eval_runs_drl_nav_with_its_own_lidar(untrained):
    policy = make_policy("drl-nav", untrained[1])
    res = run_episode(policy, EpisodeSpec("circle_eval", agents=3, seed=0, neighbours="truth",
                                          max_time_s=0.5))
    assert res.method == "drl-nav" and len(res.records) == 3
    assert policy.context.lidar.beams == 512 and not policy.stats["resampled"]
    assert policy.stats["steps"] == 5


def test_giant_train_variant_exports_model_and_card(tmp_path):
    out = tmp_path / "run"
    robots = "{" + ", ".join(f'"{n}": [2, 3]' for n in SCENARIOS) + "}"
    code = main(["--variant", "drl_nav", "--output-dir", str(out), "--no-progress",
                 "--set", "env.worlds=2", "--set", "env.max_robots=3", "--set",
                 f"env.robots={robots}", "--set", "bc.robot_steps=20", "--set",
                 "bc.rollout_steps=2", "--set", "bc.minibatch=16", "--set",
                 "ppo.rollout_steps=4", "--set", "ppo.minibatch=16", "--set", "ppo.epochs=1",
                 "--set", "ppo.critic_warmup_updates=1", "--set", "ppo.robot_steps=30",
                 "--set", "threads=1", "--set", "snapshot_every_s=0"])
    assert code == 0
    card = (out / "drl_nav.md").read_text()
    for text in ("variant: `drl_nav`", "--variant drl_nav", "seed: 0",
                 "behaviour cloning (DAgger)", "wall time", "## Final training metrics",
                 "drl_nav_learning_curve.png", '"collision": -15.0', '"beams": 512'):
        assert text in card, text
    assert (out / "drl_nav_learning_curve.png").stat().st_size > 0
    policy = DrlNavPolicy(out / "drl_nav.onnx")
    assert policy.onnx.metadata["giant.fov_deg"] == "180.0"


# --------------------------------------------------------------------------- the shipped model


def shipped_policy() -> DrlNavPolicy:
    """The shipped model; skip (saying why) only if the file does not exist."""
    try:
        models.shipped_file(MODEL_FILE, "DRL-Nav")
    except ModelError as e:
        pytest.skip(f"models/drl_nav.onnx is not shipped yet ({e}); train it with "
                    "`giant_train --variant drl_nav --output-dir results/train/drl_nav`")
    return DrlNavPolicy()        # a present but broken file fails here, it is not skipped


def drive(policy, sc, noise, t_max=40.0):
    from test_baselines_world import drive as drive_world

    return drive_world(policy, sc, noise=noise, t_max=t_max)


@pytest.mark.parametrize("noise", [False, True])
def test_shipped_model_avoids_a_head_on_collision(noise):
    from test_baselines_world import head_on

    world, min_d, _, params = drive(shipped_policy(), head_on(), noise)
    assert list(world.status) == [ARRIVED, ARRIVED], world.collided_with
    assert min_d > 2 * params.robot.radius
    assert world.time < 15.0


def test_shipped_model_reaches_the_goals_in_an_open_world():
    n = 4
    a = 2 * np.pi * np.arange(n) / n + 0.3
    xy = 3.0 * np.column_stack([np.cos(a), np.sin(a)])
    sc = Scenario("swap", StaticGeometry(bounds=(-5, -5, 5, 5)),
                  np.column_stack([xy, a + np.pi]), -xy)
    world, min_d, _, params = drive(shipped_policy(), sc, noise=True)
    assert list(world.status) == [ARRIVED] * n, world.collided_with
    assert min_d > 2 * params.robot.radius


def test_run_time_needs_no_torch():
    import subprocess
    import sys

    code = ("import sys, giant_experiments.baselines.drl_nav; "
            "print([m for m in ('rclpy', 'torch') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == "[]"

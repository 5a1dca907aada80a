"""GIANT network, ONNX export/inference, model validation and the controller's safety gating.

Models are randomly initialised networks exported into a temporary directory: the shipped
models are produced by training, never by the tests.
"""

from __future__ import annotations

import math

import giant_local_nav.models as models
import numpy as np
import onnx
import pytest
import torch
from giant_common.robot import shared_params
from giant_experiments.network import (
    ActorCritic,
    NetConfig,
    as_tensors,
    example_inputs,
    export_onnx,
)
from giant_local_nav.controller import LocalNavigator, Status
from giant_local_nav.models import ModelError, resolve_model, shipped_model
from giant_local_nav.observation import (
    ObservationConfig,
    build_observation,
    disc_neighbours,
    input_names,
    neighbour_graph,
    running_target,
)
from giant_local_nav.onnx_policy import OnnxPolicy

CFG = ObservationConfig.default()
VARIANTS = ("giant", "no_gp", "no_gnn")


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, tuple[ActorCritic, object]]:
    """One random model per variant, exported once for the module."""
    out = {}
    d = tmp_path_factory.mktemp("models")
    for k, variant in enumerate(VARIANTS):
        torch.manual_seed(k)
        model = ActorCritic(variant, CFG).eval()
        out[variant] = (model, export_onnx(model, d / f"{variant}.onnx"))
    return out


# --------------------------------------------------------------------------- network

@pytest.mark.parametrize("variant", VARIANTS)
def test_torch_onnx_parity(exported, variant) -> None:
    model, path = exported[variant]
    policy = OnnxPolicy(path, CFG, variant)
    for batch, k in [(1, 0), (1, 1), (7, 5), (33, 16), (4, 40)]:
        x = example_inputs(CFG, variant, batch, k, seed=batch + k)
        with torch.no_grad():
            ref = model.actor(x).numpy()
        got = policy({n: v.numpy() for n, v in x.items()})
        assert got.shape == (batch, 2)
        np.testing.assert_allclose(got, ref, atol=1e-5, rtol=0)


@pytest.mark.parametrize("beams", [120, 121, 90, 64])
@pytest.mark.parametrize("frames", [1, 3])
def test_lidar_encoder_training_form_is_the_conv1d_layers(beams, frames) -> None:
    """The encoder's torch forward (im2col + channels-last 2-D layers, for speed) computes
    the Conv1d/MaxPool layers' function and gradients from the same weights, odd lengths
    included; its index buffer is not part of the checkpointed state."""
    from giant_experiments.network import LidarEncoder

    torch.manual_seed(beams + frames)
    enc = LidarEncoder(frames, beams, NetConfig())
    assert "_patches" not in enc.state_dict()
    x = torch.rand(9, 3, beams)[:, -frames:]                # a slice, as the backbone's
    grads = []
    for form in (lambda f: enc.fc(enc.conv(f)), enc):
        enc.zero_grad()
        out = form(x)
        (out * torch.linspace(-1, 1, out.shape[1])).sum().backward()
        grads.append((out.detach(), [p.grad.clone() for p in enc.parameters()]))
    (ref, ref_grads), (got, got_grads) = grads
    assert ref.abs().max() > 0.01
    torch.testing.assert_close(got, ref, atol=1e-6, rtol=1e-5)
    for g, r in zip(got_grads, ref_grads, strict=True):
        torch.testing.assert_close(g, r, atol=1e-5, rtol=1e-4)


def test_outputs_within_action_ranges(exported) -> None:
    model, _ = exported["giant"]
    with torch.no_grad():
        for layer in model.actor.head.parameters():     # large logits must still saturate
            layer.mul_(1000.0)
        a = model.actor(example_inputs(CFG, "giant", 64, 4))
        for layer in model.actor.head.parameters():
            layer.div_(1000.0)
    assert torch.all((a[:, 0] >= 0) & (a[:, 0] <= 1)) and torch.all(a[:, 1].abs() <= 1)


def test_graph_output_independent_of_padding_and_zero_neighbours(exported) -> None:
    model, path = exported["giant"]
    policy = OnnxPolicy(path, CFG, "giant")
    rng = np.random.default_rng(0)
    poses = np.zeros((2, 3))
    pts, vel = rng.uniform(-2, 2, (2, 3, 2)), rng.uniform(-1, 1, (2, 3, 2))
    base = example_inputs(CFG, "giant", 2, 1, seed=3)
    results = []
    for pad in (3, 9, CFG.max_neighbours):
        g = neighbour_graph(pts, vel, poses, CFG, pad_to=pad)
        x = {**{n: v.numpy() for n, v in base.items()}, "nodes": g.nodes, "mask": g.mask}
        results.append(policy(x))
    np.testing.assert_allclose(results[0], results[1], atol=1e-6)
    np.testing.assert_allclose(results[0], results[2], atol=1e-6)
    # no neighbours: K = 0, or only padding rows -- the same action
    x0 = {n: v.numpy() for n, v in base.items()}
    empty = {**x0, "nodes": np.zeros((2, 0, 5), np.float32), "mask": np.zeros((2, 0), np.float32)}
    padded = {**x0, "nodes": rng.normal(size=(2, 4, 5)).astype(np.float32),
              "mask": np.zeros((2, 4), np.float32)}
    np.testing.assert_allclose(policy(empty), policy(padded), atol=1e-6)
    with torch.no_grad():
        ref = model.actor(as_tensors(empty)).numpy()
    np.testing.assert_allclose(policy(empty), ref, atol=1e-5)


def test_batched_observation_feeds_training_network() -> None:
    """64 worlds x 16 robots shape path: ground-truth neighbours -> observation -> PPO pair."""
    w, n = 3, 4
    rng = np.random.default_rng(2)
    pos = rng.uniform(0, 4, (w, n, 2))
    poses = np.concatenate([pos, rng.uniform(-3, 3, (w, n, 1))], -1).reshape(-1, 3)
    pts, vel, valid = disc_neighbours(pos, rng.uniform(-1, 1, (w, n, 2)),
                                      shared_params().robot.radius)
    graph = neighbour_graph(pts.reshape(w * n, n - 1, 2), vel.reshape(w * n, n - 1, 2), poses,
                            CFG, valid.reshape(w * n, n - 1))
    paths = np.tile(np.column_stack([np.linspace(0, 6, 20), np.full(20, 2.0)]), (w * n, 1, 1))
    target = running_target(paths, poses, CFG.horizon)
    obs = build_observation(CFG, "giant", rng.uniform(0, 5, (w * n, CFG.frames, CFG.beams)),
                            poses, rng.uniform(0, 1, (w * n, 2)), paths[:, -1], target, graph)
    model = ActorCritic("giant", CFG, NetConfig(trunk=64))
    dist, value = model(as_tensors(obs))
    assert dist.mean.shape == (w * n, 2) and value.shape == (w * n,)
    loss = -dist.log_prob(dist.sample()).sum() + value.pow(2).mean()
    loss.backward()
    grads = [p.grad for p in model.parameters() if p.requires_grad]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert model.actor.log_std.grad.abs().sum() > 0
    assert model.critic.backbone.gnn.node[0].weight.grad.abs().sum() > 0


@pytest.mark.parametrize("variant", VARIANTS)
def test_variants_drop_their_inputs(exported, variant) -> None:
    model, path = exported[variant]
    assert model.actor.backbone.inputs == input_names(variant)
    assert (model.actor.backbone.gnn is None) == (variant == "no_gnn")
    proto = onnx.load(path)
    assert [i.name for i in proto.graph.input] == list(input_names(variant))
    assert [o.name for o in proto.graph.output] == ["action"]
    meta = {p.key: p.value for p in proto.metadata_props}
    assert meta["giant.variant"] == variant
    assert meta["giant.beams"] == str(CFG.beams) and meta["giant.horizon"] == str(CFG.horizon)
    assert meta["giant.layout_version"] == str(CFG.layout_version)


# --------------------------------------------------------------------------- model validation

def test_missing_model_names_the_expected_inputs(tmp_path) -> None:
    with pytest.raises(ModelError, match=r"not found.*scans \(batch, 3, 120\)"):
        OnnxPolicy(tmp_path / "nope.onnx", CFG, "giant")
    with pytest.raises(ModelError, match="model file not found"):
        resolve_model(tmp_path / "nope.onnx", "giant")


def test_corrupt_model(tmp_path) -> None:
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x08\x01garbage" * 50)
    with pytest.raises(ModelError, match=r"not a readable ONNX model.*mask \(batch, neighbours\)"):
        OnnxPolicy(bad, CFG, "giant")


def test_wrong_variant_and_layout_are_rejected(exported, tmp_path) -> None:
    _, no_gp = exported["no_gp"]
    with pytest.raises(ModelError, match=r"input names: missing \[.path.\], unexpected \[\]"):
        OnnxPolicy(no_gp, CFG, "giant")
    model, path = exported["giant"]
    other = ObservationConfig(**{**CFG.__dict__, "horizon": CFG.horizon + 2})
    with pytest.raises(ModelError, match=rf"horizon: model {CFG.horizon}, expected"):
        OnnxPolicy(path, other, "giant")
    small = ObservationConfig(**{**CFG.__dict__, "beams": 60})
    p60 = export_onnx(ActorCritic("giant", small), tmp_path / "b60.onnx")
    with pytest.raises(ModelError, match=r"scans has shape \(batch, 3, 60\)"):
        OnnxPolicy(p60, CFG, "giant")
    proto = onnx.load(path)                           # right graph, no metadata at all
    del proto.metadata_props[:]
    onnx.save(proto, tmp_path / "nometa.onnx")
    with pytest.raises(ModelError, match="layout_version: missing"):
        OnnxPolicy(tmp_path / "nometa.onnx", CFG, "giant")


def test_shipped_model_lookup(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(models, "model_dirs", lambda: [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(ModelError, match=r"giant_no_gnn\.onnx not found.*'.*/a/giant_no_gnn"):
        shipped_model("no_gnn")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "giant_no_gnn.onnx").write_bytes(b"x")
    assert shipped_model("no_gnn") == tmp_path / "b" / "giant_no_gnn.onnx"
    assert resolve_model("", "no_gnn") == tmp_path / "b" / "giant_no_gnn.onnx"
    real = models.Path(models.__file__).resolve().parent / "models"
    monkeypatch.undo()
    assert real in models.model_dirs()


# --------------------------------------------------------------------------- controller

class FakePolicy:
    """Records calls; returns a fixed action (or NaN / raises) per robot."""

    def __init__(self, action=(0.5, -0.5)) -> None:
        self.action, self.calls = np.asarray(action, float), []

    def __call__(self, obs):
        self.calls.append({k: v.copy() for k, v in obs.items()})
        if self.action is None:
            raise RuntimeError("boom")
        return np.tile(self.action, (len(obs["scans"]), 1))


def _ready_nav(policy, n: int = 2, variant: str = "giant", **kw) -> LocalNavigator:
    sp = shared_params()
    nav = LocalNavigator(n, policy, CFG, variant, goal_tolerance=sp.episode.goal_tolerance,
                         stale_timeout_s=0.5, **kw)
    a0, inc = -math.pi, 2 * math.pi / CFG.beams
    for i in range(n):
        nav.set_scan(i, np.full(CFG.beams, np.inf), a0, inc, 0.0, CFG.range_max, 10.0)
        nav.set_odom(i, (0.0, float(i), 0.0), (0.2, 0.0), 10.0)
        nav.set_goal(i, (5.0, float(i)))
        nav.set_plan(i, np.column_stack([np.linspace(0, 5, 15), np.full(15, float(i))]))
        nav.set_neighbours(i, np.zeros((0, 2)), np.zeros((0, 2)), 10.0)
    return nav


def test_padded_rows_grow_clear_and_gather() -> None:
    from giant_local_nav.padded import PaddedRows

    rows = PaddedRows(3, 2, capacity=2)
    rows.set(0, np.ones((5, 2)))                       # longer than the capacity: grows
    rows.set(1, np.full((1, 2), 7.0))
    values, lengths = rows.gather(np.array([1, 0]))
    assert values.shape == (2, 5, 2) and lengths.tolist() == [1, 5]
    np.testing.assert_array_equal(values[0, :1], [[7.0, 7.0]])
    np.testing.assert_array_equal(values[1], np.ones((5, 2)))
    rows.clear(0)
    values, lengths = rows.gather(np.array([0, 2]))
    assert values.shape == (2, 1, 2) and lengths.tolist() == [0, 0]


def test_observation_ignores_what_a_shorter_plan_or_fewer_neighbours_left_behind() -> None:
    """The pre-padded plans and neighbours keep stale entries past each row's length: a
    robot whose plan and neighbours shrank observes exactly what a fresh controller does,
    alone or batched with a robot that has more."""
    rng = np.random.default_rng(4)
    long_plan = np.column_stack([np.linspace(0, 5, 30), rng.uniform(-1, 1, 30)])
    short_plan = np.column_stack([np.linspace(0, 5, 6), np.zeros(6)])
    pts, vel = rng.uniform(-2, 2, (9, 2)), rng.uniform(-1, 1, (9, 2))
    used = _ready_nav(FakePolicy((0.5, 0.0)), n=2)
    fresh = _ready_nav(FakePolicy((0.5, 0.0)), n=2)
    used.set_plan(0, long_plan)
    used.set_neighbours(0, pts, vel, 10.0)
    used.observe([0, 1])
    for nav in (used, fresh):
        nav.set_plan(0, short_plan)
        nav.set_neighbours(0, pts[:2], vel[:2], 10.0)
        nav.set_neighbours(1, pts[2:5], vel[2:5], 10.0)
    for robots in ([0], [0, 1], [1, 0]):
        got, want = used.observe(robots)[0], fresh.observe(robots)[0]
        assert got.keys() == want.keys()
        for key in got:
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)


def test_controller_drives_all_ready_robots_in_one_call() -> None:
    policy = FakePolicy((0.5, -0.5))
    nav = _ready_nav(policy, n=3)
    cmds, status = nav.step([0, 1, 2], 10.1)
    assert status == [Status.OK] * 3 and len(policy.calls) == 1
    np.testing.assert_allclose(cmds, [[0.5 * CFG.v_max, -0.5 * CFG.w_max]] * 3)
    assert policy.calls[0]["nodes"].shape == (3, 1, 5)     # zero neighbours: one padded node
    assert policy.calls[0]["mask"].sum() == 0


def test_from_params_configures_the_navigator_from_local_nav_yaml() -> None:
    from dataclasses import replace

    from giant_local_nav.params import local_nav_params

    lp = local_nav_params()
    robot = replace(shared_params().robot, v_max=0.5, w_max=1.25)
    nav = LocalNavigator.from_params(lp, 2, FakePolicy(), CFG, robot=robot, goal_tolerance=0.3)
    assert (nav.n, nav.variant) == (2, lp.variant)
    assert nav.goal_tolerance == pytest.approx(0.3 - lp.arrival_margin_m)
    assert (nav.stale_timeout, nav.goal_hysteresis, nav.plan_goal_tolerance,
            nav.max_plan_distance, nav.max_nan_fraction) == (
        lp.stale_timeout_s, lp.goal_hysteresis_m, lp.plan_goal_tolerance_m,
        lp.max_plan_distance_m, lp.max_nan_fraction)
    assert (nav.v_max, nav.w_max) == (0.5, 1.25)
    assert nav.use_neighbours == (lp.neighbour_source == "tracker")
    alone = LocalNavigator.from_params(replace(lp, neighbour_source="none"), 1, FakePolicy(),
                                       CFG, "no_gp", robot=robot, goal_tolerance=0.3)
    assert alone.variant == "no_gp" and not alone.use_neighbours
    with pytest.raises(ValueError, match="arrival_margin_m"):
        LocalNavigator.from_params(lp, 1, FakePolicy(), CFG, robot=robot,
                                   goal_tolerance=lp.arrival_margin_m)


def test_the_node_and_the_evaluation_build_the_navigator_alike() -> None:
    """Both call ``LocalNavigator.from_params`` and neither the constructor: the evaluation
    measures the gating the node applies, by construction."""
    import ast
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "src"
    for path in (src / "giant_local_nav/giant_local_nav/node.py",
                 src / "giant_experiments/giant_experiments/evaluation/giant_policy.py"):
        calls = [ast.unparse(n.func) for n in ast.walk(ast.parse(path.read_text()))
                 if isinstance(n, ast.Call)]
        assert calls.count("LocalNavigator.from_params") == 1, path
        assert "LocalNavigator" not in calls, path


def test_controller_stops_without_goal_or_plan() -> None:
    a0, inc = -math.pi, 2 * math.pi / CFG.beams
    nav = LocalNavigator(1, FakePolicy(), CFG, "giant", goal_tolerance=0.2, stale_timeout_s=0.5)
    assert nav.step([0], 0.0)[1] == [Status.NO_SCAN]
    nav.set_scan(0, np.ones(CFG.beams), a0, inc, 0.0, 3.5, 0.0)
    nav.set_odom(0, (0, 0, 0), (0, 0), 0.0)
    nav.set_neighbours(0, np.zeros((0, 2)), np.zeros((0, 2)), 0.0)
    cmds, status = nav.step([0], 0.1)
    assert status == [Status.NO_GOAL] and np.all(cmds == 0)
    nav.set_goal(0, (3.0, 0.0))
    assert nav.step([0], 0.1)[1] == [Status.NO_PLAN]
    nav.set_plan(0, np.zeros((0, 2)))
    assert nav.step([0], 0.1)[1] == [Status.EMPTY_PLAN]
    nav.set_plan(0, [[0.0, 0.0], [3.0, 0.0]])
    assert nav.step([0], 0.1)[1] == [Status.OK]


def test_controller_stops_off_its_plan_even_for_absurd_odometry() -> None:
    """Farther than max_plan_distance from every plan point -> OFF_PLAN and a zero command;
    a finite but absurd pose (1e200 m, its square overflows) is off the plan too, silently."""
    import warnings

    a0, inc = -math.pi, 2 * math.pi / CFG.beams
    nav = LocalNavigator(1, FakePolicy(), CFG, "giant", goal_tolerance=0.2, stale_timeout_s=0.5,
                         max_plan_distance=2.0)
    nav.set_scan(0, np.ones(CFG.beams), a0, inc, 0.0, 3.5, 0.0)
    nav.set_neighbours(0, np.zeros((0, 2)), np.zeros((0, 2)), 0.0)
    nav.set_goal(0, (3.0, 0.0))
    nav.set_plan(0, [[0.0, 0.0], [3.0, 0.0]])
    for y, expected in ((1.9, Status.OK), (2.1, Status.OFF_PLAN), (1e200, Status.OFF_PLAN)):
        nav.set_odom(0, (0.0, y, 0.0), (0, 0), 0.0)    # nearest plan point: (0, 0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            cmds, status = nav.step([0], 0.1)
        assert status == [expected], y
        if expected is not Status.OK:
            assert np.all(cmds == 0)


def test_controller_stale_inputs_and_goal_reached() -> None:
    policy = FakePolicy()
    nav = _ready_nav(policy)
    assert nav.step([0, 1], 10.4)[1] == [Status.OK, Status.OK]
    cmds, status = nav.step([0, 1], 10.6)                     # everything is 0.6 s old
    assert status == [Status.STALE_SCAN] * 2 and np.all(cmds == 0)
    a0, inc = -math.pi, 2 * math.pi / CFG.beams
    nav.set_scan(0, np.ones(CFG.beams), a0, inc, 0.0, 3.5, 10.6)
    assert nav.step([0], 10.6)[1] == [Status.STALE_ODOM]
    nav.set_odom(0, (1.0, 0.0, 0.0), (0.0, 0.0), 10.6)
    assert nav.step([0], 10.6)[1] == [Status.STALE_NEIGHBOURS]
    nav.set_neighbours(0, [[6.0, 0.0]], [[0.0, 0.0]], 10.6)
    assert nav.step([0], 10.6)[1] == [Status.OK]
    nav.set_odom(0, (4.9, 0.05, 0.0), (0.0, 0.0), 10.6)       # within 0.2 m of (5, 0)
    cmds, status = nav.step([0], 10.6)
    assert status == [Status.AT_GOAL] and np.all(cmds == 0)
    assert nav.errors == 0
    # Hysteresis: a noisy reading just beyond the tolerance does not restart the robot...
    nav.goal_hysteresis = 0.15
    nav.set_odom(0, (4.75, 0.0, 0.0), (0.0, 0.0), 10.6)
    assert nav.step([0], 10.6)[1] == [Status.AT_GOAL]
    # ... beyond tolerance + hysteresis it drives again, and a new goal clears the latch.
    nav.set_odom(0, (4.6, 0.0, 0.0), (0.0, 0.0), 10.6)
    assert nav.step([0], 10.6)[1] == [Status.OK]
    nav.set_odom(0, (4.9, 0.0, 0.0), (0.0, 0.0), 10.6)
    assert nav.step([0], 10.6)[1] == [Status.AT_GOAL]
    nav.set_goal(0, (4.9, 0.3))
    nav.set_odom(0, (4.9, 0.05, 0.0), (0.0, 0.0), 10.6)      # 0.25 m from the new goal
    assert nav.step([0], 10.6)[1] == [Status.OK]


def test_controller_nan_output_and_policy_failure_stop_and_count() -> None:
    policy = FakePolicy((float("nan"), 0.3))
    nav = _ready_nav(policy)
    cmds, status = nav.step([0, 1], 10.0)
    assert status == [Status.BAD_OUTPUT] * 2 and np.all(cmds == 0) and nav.errors == 2
    policy.action = None                                       # the policy raises
    cmds, status = nav.step([1], 10.0)
    assert status == [Status.POLICY_ERROR] and np.all(cmds == 0) and nav.errors == 3


def test_controller_with_onnx_policy_and_neighbour_source_none(exported) -> None:
    _, path = exported["giant"]
    policy = OnnxPolicy(path, CFG, "giant")
    nav = _ready_nav(policy, n=2, use_neighbours=False)
    nav.neighbours_time[:] = np.nan                           # never needed with source none
    cmds, status = nav.step([0, 1], 10.0)
    assert status == [Status.OK, Status.OK]
    assert np.all((cmds[:, 0] >= 0) & (cmds[:, 0] <= CFG.v_max))
    assert np.all(np.abs(cmds[:, 1]) <= CFG.w_max)
    obs, _ = nav.observe([0, 1])
    np.testing.assert_allclose(cmds, np.clip(policy(obs), [0, -1], [1, 1])
                               * [CFG.v_max, CFG.w_max], atol=1e-6)



@pytest.mark.parametrize(("modules", "banned"), [
    ("giant_local_nav.node", "torch"),       # the node runs ONNX only
    ("giant_local_nav.controller, giant_local_nav.onnx_policy, giant_local_nav.models, "
     "giant_experiments.network, giant_bringup.bench.policy", "rclpy"),   # cores: no ROS
])
def test_import_boundaries(modules, banned) -> None:
    import subprocess
    import sys

    code = (f"import sys, {modules}\n"
            f"bad = [m for m in sys.modules if m.split('.')[0] == '{banned}']\n"
            "assert not bad, bad[:5]")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr


def test_stop_distance_leaves_room_for_the_worst_odometry_error() -> None:
    """A robot stops only where even the worst odometry error (uniform per axis, robot.yaml)
    keeps its true centre inside the simulator's goal tolerance: it can never park outside."""
    from giant_common.robot import shared_params
    from giant_local_nav.params import local_nav_params

    from giant_common.config import ConfigError

    sp, lp = shared_params(), local_nav_params()
    stop = lp.stop_distance(sp.episode.goal_tolerance)
    assert 0.0 < stop < sp.episode.goal_tolerance
    assert stop + math.hypot(sp.noise.position_m, sp.noise.position_m) <= sp.episode.goal_tolerance
    with pytest.raises(ConfigError, match="arrival_margin_m"):
        lp.stop_distance(lp.arrival_margin_m)


def test_controller_target_keeps_its_progress_along_the_plan() -> None:
    """The navigator searches the running target from the robot's progress (PathProgress):
    pushed against the wall under the plan's last leg it still aims at the door; the same
    plan re-sent keeps the progress, a new plan starts over."""
    from dataclasses import replace

    cfg = replace(CFG, path_window=10)
    a0, inc = -math.pi, 2 * math.pi / cfg.beams
    nav = LocalNavigator(1, FakePolicy(), cfg, "giant", goal_tolerance=0.2, stale_timeout_s=0.5)
    out = np.column_stack([np.linspace(-4.0, 0.0, 17), np.full(17, -1.0)])
    back = np.column_stack([np.linspace(0.0, -4.0, 17), np.full(17, 0.3)])
    plan = np.vstack([out, [[0.0, -0.5]], back])      # to a door at x = 0 and back west
    nav.set_scan(0, np.ones(cfg.beams), a0, inc, 0.0, 3.5, 0.0)
    nav.set_neighbours(0, np.zeros((0, 2)), np.zeros((0, 2)), 0.0)
    nav.set_goal(0, (-4.0, 0.3))
    nav.set_plan(0, plan)
    for x in np.linspace(-4.0, -3.0, 11):
        nav.set_odom(0, (x, -1.0, 0.0), (0.5, 0.0), 0.0)
        nav.observe([0])
    nav.set_odom(0, (-3.0, -0.25, 0.0), (0.0, 0.0), 0.0)   # nearer the far leg than this one
    assert nav.observe([0])[1].point[0, 1] == pytest.approx(-1.0)
    nav.set_plan(0, plan.copy())                           # the same plan again
    assert nav.observe([0])[1].point[0, 1] == pytest.approx(-1.0)
    nav.set_plan(0, plan + [0.0, 1e-3])                    # a new plan: whole-path search
    assert nav.observe([0])[1].point[0, 1] > 0.0

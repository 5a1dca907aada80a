"""``giant_bench train``: both recipes measured in one run, the end-to-end budget arithmetic,
the ratio, and the bf16 detection (tiny worlds; no timing is asserted)."""

import math

import pytest

torch = pytest.importorskip("torch")

from giant_bringup.bench import train as bench  # noqa: E402
from giant_experiments.training.config import from_dict, load_train_config  # noqa: E402
from giant_experiments.training.train import Trainer  # noqa: E402

from giant_common.config import config_dir  # noqa: E402


def tiny(file: str):
    """A recipe file at toy size: its epochs, critic, budgets and stages kept."""
    d = load_train_config(config_dir() / file).to_dict()
    d["threads"] = 1
    d["device"] = "cpu"
    d["env"].update(worlds=2, max_robots=4,
                    robots={s: [2, 4] for s in d["env"]["scenarios"]})
    d["ppo"].update(rollout_steps=4, minibatch=12)
    d["bc"].update(rollout_steps=4, minibatch=12, buffer_size=256)
    return from_dict(d)


def expected_e2e(bc_rate, ppo_rate, bc_budget, ppo_budget, cap_h):
    """The definition, written out again: DAgger's budget first, then PPO until its budget
    or the cap (0 = none), whichever first; robot-steps / wall seconds."""
    cap = cap_h * 3600 if cap_h else float("inf")
    t_bc = bc_budget / bc_rate if bc_budget else 0.0
    if t_bc >= cap:
        return bc_rate
    t_ppo = min(ppo_budget / ppo_rate, cap - t_bc)
    return (bc_budget + t_ppo * ppo_rate) / (t_bc + t_ppo)


@pytest.mark.parametrize("bc_rate, ppo_rate, bc_budget, ppo_budget, cap_h", [
    (1000.0, 500.0, 4e6, 2e7, 3.0),    # the cap ends PPO
    (1000.0, 500.0, 4e6, 1e5, 3.0),    # PPO's budget ends first
    (1000.0, 500.0, 4e6, 2e7, 0.0),    # no cap: the budgets alone
    (100.0, 500.0, 4e6, 2e7, 3.0),     # DAgger alone outlasts the cap
    (None, 250.0, 0.0, 2e7, 3.0),      # no warm start (the paper's recipe)
])
def test_end_to_end_follows_the_budgets(bc_rate, ppo_rate, bc_budget, ppo_budget, cap_h):
    e2e = bench.end_to_end(bc_rate, ppo_rate, bc_budget, ppo_budget, cap_h)
    want = expected_e2e(bc_rate, ppo_rate, bc_budget, ppo_budget, cap_h)
    assert e2e["robot_steps_per_s"] == pytest.approx(want, abs=0.05)
    steps = e2e["bc_robot_steps"] + e2e["ppo_robot_steps"]
    assert steps / (e2e["wall_h"] * 3600) == pytest.approx(want, rel=1e-3)
    if cap_h:
        assert e2e["wall_h"] <= cap_h + 1e-9
    assert e2e["ppo_robot_steps"] <= ppo_budget + 0.5


def test_end_to_end_hand_example():
    # 4e6 DAgger steps at 1000/s = 4000 s; PPO at 500/s for the remaining 6800 s of 3 h
    e2e = bench.end_to_end(1000.0, 500.0, 4e6, 2e7, 3.0)
    assert e2e["bc_robot_steps"] == 4_000_000 and e2e["ppo_robot_steps"] == 3_400_000
    assert e2e["wall_h"] == pytest.approx(3.0)
    assert e2e["robot_steps_per_s"] == pytest.approx(7.4e6 / 10800, abs=0.05)
    # no cap: 4000 s + 2e7 / 500 = 40000 s
    e2e = bench.end_to_end(1000.0, 500.0, 4e6, 2e7, 0.0)
    assert e2e["ppo_robot_steps"] == 20_000_000
    assert e2e["robot_steps_per_s"] == pytest.approx(2.4e7 / 44000, abs=0.05)
    assert bench.end_to_end(None, 500.0, 0.0, 0.0, 0.0)["robot_steps_per_s"] is None


def test_bf16_flags_read_from_cpuinfo(tmp_path):
    p = tmp_path / "cpuinfo"
    p.write_text("processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512_bf16\n\n"
                 "processor\t: 1\nflags\t\t: fpu avx2 amx_bf16 avx512_bf16\n")
    assert bench.bf16_flags(p) == {"amx_bf16": False, "avx512_bf16": True}
    assert bench.bf16_flags(tmp_path / "missing") == {"amx_bf16": None, "avx512_bf16": None}


def test_rounds_must_be_a_positive_integer(monkeypatch):
    configs = {"shipped": None, "paper": None}       # never built: the check comes first
    monkeypatch.setenv(bench.ROUNDS_ENV, "0")
    with pytest.raises(ValueError, match=f"{bench.ROUNDS_ENV} must be an integer >= 1"):
        bench.run(configs)
    monkeypatch.setenv(bench.ROUNDS_ENV, "two")
    with pytest.raises(ValueError, match=bench.ROUNDS_ENV):
        bench.run(configs)


def test_section_measures_both_recipes_interleaved(monkeypatch):
    calls = []   # (recipe, stage, stage the round reported, log-std before the round)

    def spy(method):
        def wrapped(self):
            name = "shipped" if self.cfg.bc.robot_steps > 0 else "paper"
            before = self.model.actor.log_std.mean().item()
            row = method(self)
            calls.append((name, method.__name__, row["stage"], before))
            return row
        return wrapped

    monkeypatch.setattr(Trainer, "bc_round", spy(Trainer.bc_round))
    monkeypatch.setattr(Trainer, "ppo_round", spy(Trainer.ppo_round))
    configs = {"shipped": tiny("train.yaml"), "paper": tiny("train_paper.yaml")}
    monkeypatch.setenv(bench.ROUNDS_ENV, "2")
    monkeypatch.setenv(bench.ACTOR_ENV, "none")
    out = bench.run(configs)["train"]
    assert out["actor"].startswith("untrained")

    # one warm-up, then two timed rounds; the recipes alternate
    order = [("shipped", "bc_round"), ("paper", "ppo_round"), ("shipped", "ppo_round")]
    assert [c[:2] for c in calls] == order * 3
    # the timed PPO rounds update the actor, from the exploration noise a real run has
    timed_ppo = [c for c in calls[3:] if c[1] == "ppo_round"]
    assert all(c[2] == "ppo" for c in timed_ppo)
    std0 = configs["shipped"].ppo.init_log_std
    for name, _, _, log_std in timed_ppo:
        assert (abs(log_std - std0) < 0.01) == (name == "shipped")

    assert out["target_ratio"] == 4.0 and out["rounds_per_stage"] == 2
    assert out["dtype"] == "fp32"
    flags = bench.bf16_flags()
    assert out["bf16"] == {"cpu_amx_bf16": flags["amx_bf16"],
                           "cpu_avx512_bf16": flags["avx512_bf16"],
                           "available": any(flags.values())}
    rec = out["recipes"]
    assert set(rec) == {"shipped", "paper"}
    assert set(rec["shipped"]["stages"]) == {"bc", "ppo"} and set(rec["paper"]["stages"]) == {"ppo"}
    for name, r in rec.items():
        cfg = configs[name]
        assert r["ppo_epochs"] == cfg.ppo.epochs and r["critic_scale"] == cfg.ppo.critic_scale
        assert r["budget"] == {"bc_robot_steps": cfg.bc.robot_steps,
                               "ppo_robot_steps": cfg.ppo.robot_steps,
                               "max_wall_h": cfg.max_wall_h}
        for st in r["stages"].values():
            assert st["rounds"] == 2 and st["robot_steps"] > 0 and st["seconds"] > 0
            # seconds as reported (to 0.1 ms), the rate to 0.1 robot-steps/s
            lo, hi = (st["robot_steps"] / (st["seconds"] + d) for d in (5e-5, -5e-5))
            assert lo - 0.05 <= st["robot_steps_per_s"] <= hi + 0.05
        ppo = r["stages"]["ppo"]
        # collection and update split the round: 1/rate = 1/collect + 1/update
        assert 1 / ppo["robot_steps_per_s"] == pytest.approx(
            1 / ppo["collect_robot_steps_per_s"] + 1 / ppo["update_robot_steps_per_s"], rel=1e-2)
        bc_rate = r["stages"]["bc"]["robot_steps_per_s"] if "bc" in r["stages"] else None
        want = expected_e2e(bc_rate, ppo["robot_steps_per_s"], cfg.bc.robot_steps,
                            cfg.ppo.robot_steps, cfg.max_wall_h)
        assert r["end_to_end_robot_steps_per_s"] == pytest.approx(want, rel=1e-3)
        assert r["end_to_end"]["robot_steps_per_s"] == r["end_to_end_robot_steps_per_s"]
        bound = r["update_matmul_bound"]
        assert bound["minibatch"] == cfg.ppo.minibatch
        assert ("bf16_robot_steps_per_s" in bound) == out["bf16"]["available"]
        assert bound["best_robot_steps_per_s"] > 0
        assert math.isfinite(r["update_gflop_per_s"]) and r["update_gflop_per_s"] > 0
    # the diagnostics take each recipe's network: per epoch, the shipped critic costs less
    per_epoch = {n: r["update_mflop_per_robot_step"] / r["ppo_epochs"] for n, r in rec.items()}
    assert per_epoch["shipped"] < per_epoch["paper"]
    shipped, paper = (rec[n]["end_to_end_robot_steps_per_s"] for n in ("shipped", "paper"))
    assert out["ratio_vs_paper_recipe"] == pytest.approx(shipped / paper, rel=1e-3)


def test_both_recipes_drive_with_the_named_trained_actor(tmp_path, monkeypatch):
    """GIANT_BENCH_TRAIN_ACTOR: both recipes' actors get that checkpoint's actor weights
    (their critics stay their own); a missing named checkpoint is an error naming it."""
    from giant_experiments.training.checkpoint import save_checkpoint

    donor = Trainer(tiny("train.yaml"), out=None, device=torch.device("cpu"))
    with torch.no_grad():
        for p in donor.model.actor.parameters():
            p.add_(0.5)
    path = save_checkpoint(tmp_path / "checkpoint.pt", donor.checkpoint_payload())
    built = []
    real_build = bench.Recipe.build.__func__

    def spy(cls, name, cfg, actor=None):
        r = real_build(cls, name, cfg, actor)
        built.append(r)
        return r

    monkeypatch.setattr(bench.Recipe, "build", classmethod(spy))
    monkeypatch.setenv(bench.ROUNDS_ENV, "1")
    monkeypatch.setenv(bench.ACTOR_ENV, str(path))
    out = bench.run({"shipped": tiny("train.yaml"), "paper": tiny("train_paper.yaml")})["train"]
    assert out["actor"] == str(path)
    want = donor.model.actor.state_dict()
    for r in built:
        got = r.trainer.model.actor.state_dict()
        # everything but the exploration std, which the first PPO update sets (shipped)
        for k, v in want.items():
            if k != "log_std":
                assert torch.equal(got[k], v), k
    monkeypatch.setenv(bench.ACTOR_ENV, str(tmp_path / "missing.pt"))
    with pytest.raises(ValueError, match=bench.ACTOR_ENV):
        bench.run({"shipped": tiny("train.yaml"), "paper": tiny("train_paper.yaml")})

"""Evaluation metrics on hand-made episodes, reproducibility, and the table writer."""

import json

import eval_reference
import numpy as np
import pytest
from giant_experiments.evaluation.harness import EpisodeSpec, run_episode
from giant_experiments.evaluation.metrics import (
    COLLISION,
    STUCK,
    SUCCESS,
    RobotRecord,
    aggregate,
    collision_partners,
    robot_records,
)
from giant_experiments.evaluation.table import Cell, load_cell, save_cell, write_table
from giant_sim.controllers import goal_seeking
from giant_sim.lidar import beam_angles
from giant_sim.world import ACTIVE, ARRIVED, COLLIDED


class Seek:
    """A simple policy through the harness (the built-in controller on the running target)."""

    name = "seek"

    def reset(self, ctx):
        self.ctx, self.angles = ctx, beam_angles(ctx.lidar)

    def act(self, s):
        t = np.where(np.isnan(s.targets), s.goals, s.targets)
        c = goal_seeking(s.poses, t, s.scans, self.angles, self.ctx.robot)
        c[~s.active] = 0.0
        return c


def test_metrics_each_outcome():
    status = np.array([ARRIVED, COLLIDED, ACTIVE])
    event = np.array([12.0, 3.0, np.nan])
    T = 20
    speeds = np.zeros((T, 3))
    speeds[:, 0] = 0.5
    speeds[:5, 1] = 1.0
    speeds[:, 2] = 0.1
    moving = np.ones((T, 3), bool)
    moving[5:, 1] = False
    recs = robot_records(status, event, speeds, moving, np.array([10.0, 8.0, 6.0]), 120.0)
    assert [r.outcome for r in recs] == [SUCCESS, COLLISION, STUCK]
    assert [r.travel_time_s for r in recs] == [12.0, 120.0, 120.0]
    assert [r.avg_speed_mps for r in recs] == pytest.approx([0.5, 1.0, 0.1])
    agg = aggregate(recs)
    assert agg["success_rate"] == pytest.approx(1 / 3)
    assert agg["collision_rate"] == pytest.approx(1 / 3)
    assert agg["stuck_rate"] == pytest.approx(1 / 3)
    # mean travel (12 + 120 + 120) / 3 minus mean A* length at 1 m/s (10 + 8 + 6) / 3
    assert agg["extra_time_s"] == pytest.approx(84.0 - 8.0)
    late = robot_records(np.array([ARRIVED]), np.array([130.0]), speeds[:, :1], moving[:, :1],
                         np.array([1.0]), 120.0)
    assert late[0].outcome == STUCK


def test_collision_partners_are_what_the_robot_touched():
    """Each collided robot's record names what it touched, checked against the geometry at
    its final pose: the static world within its radius, or the named robot within two radii
    (that robot collided too); old records without a partner count as unknown."""
    from giant_common.geometry import clearance
    from giant_common.robot import shared_params
    from giant_experiments.evaluation.methods import make_policy

    r = shared_params().robot.radius
    res = run_episode(make_policy("ga3c-cadrl"), EpisodeSpec("corridor_eval", 8, 3, "truth",
                                                            "paper", 15.0), record=True)
    final = res.trajectory[-1]
    partners = collision_partners(res.records)
    assert partners["static"] >= 1 and partners["robot"] >= 1 and partners["unknown"] == 0
    for i, rec in enumerate(res.records):
        assert (rec.collided_with != "") == (rec.outcome == COLLISION)
        if rec.collided_with == "static":
            assert clearance(final[i:i + 1, :2], res.scenario.geometry)[0] <= r + 1e-6
        elif rec.collided_with:
            k = int(rec.collided_with.removeprefix("robot_"))
            assert k != i and res.records[k].outcome == COLLISION
            assert np.linalg.norm(final[i, :2] - final[k, :2]) <= 2 * r + 1e-6
    old = [RobotRecord(COLLISION, 120.0, 5.0, 0.3), RobotRecord(SUCCESS, 9.0, 5.0, 0.6)]
    assert collision_partners(old) == {"static": 0, "robot": 0, "unknown": 1}


def test_episode_is_reproducible_and_scored():
    spec = EpisodeSpec("doorway_eval", agents=5, seed=3, neighbours="truth")
    a, b = run_episode(Seek(), spec), run_episode(Seek(), spec)
    assert a.summary == b.summary
    assert a.summary["robots"] == 5
    assert a.summary["success_rate"] + a.summary["collision_rate"] + \
        a.summary["stuck_rate"] == pytest.approx(1.0)
    assert a.summary["extra_time_s"] > 0
    c = run_episode(Seek(), EpisodeSpec("doorway_eval", agents=5, seed=4, neighbours="truth"))
    assert c.summary != a.summary


def test_tracker_neighbour_source_runs():
    r = run_episode(Seek(), EpisodeSpec("circle_eval", agents=4, seed=0, neighbours="tracker",
                                        max_time_s=5.0))
    assert r.summary["robots"] == 4
    with pytest.raises(ValueError, match="accepted"):
        EpisodeSpec("circle_eval", neighbours="telepathy")


def test_harness_replans_like_planner_node():
    """A robot pushed off its path gets a new A* path from where it stands (planner.yaml
    replan.*, as planner_node); one on its path keeps it; a failed plan leaves it none."""
    from giant_common.geometry import clearance
    from giant_experiments.evaluation.harness import (
        evaluation_planner,
        plan_paths,
        replan_paths,
        replan_settings,
    )
    from giant_planner.replan import distance_to_path
    from giant_sim.scenarios import load_scenario

    sc = load_scenario("doorway_eval", agents=3, seed=0)
    planner = evaluation_planner()
    paths, _ = plan_paths(sc, planner)
    rule = replan_settings()
    distance, interval = rule
    pos = sc.starts[:, :2].copy()
    for k in range(len(paths[0]) - 1):                       # a push that lands in the open
        along = paths[0][k + 1] - paths[0][k]
        normal = np.array([along[1], -along[0]]) / np.hypot(*along)
        pos[0] = paths[0][k] + (distance + 0.3) * normal     # pushed off its path: replan
        if (clearance(pos[:1], sc.geometry)[0] > 0.6
                and distance_to_path(pos[0], paths[0]) > distance):
            break
    assert distance_to_path(pos[0], paths[0]) > distance
    pos[2] = [100.0, 100.0]                                              # off the map: fails
    last = np.zeros(3)
    kept = paths[1]
    rows = replan_paths(sc, planner, paths, last, pos, np.ones(3, bool), interval, rule)
    assert rows.tolist() == [0, 2]
    assert paths[1] is kept and last.tolist() == [interval, 0.0, interval]
    assert np.hypot(*(paths[0][0] - pos[0])) < 0.1        # the new path starts at the robot
    assert np.allclose(paths[0][-1], sc.goals[0], atol=0.05)
    assert distance_to_path(pos[0], paths[0]) < 0.1
    assert len(paths[2]) == 0                               # no plan: that robot stops
    # not again before min_interval, and never for an inactive robot
    assert len(replan_paths(sc, planner, paths, last, pos, np.ones(3, bool),
                            1.5 * interval, rule)) == 0
    assert len(replan_paths(sc, planner, paths, last, pos, np.zeros(3, bool),
                            5 * interval, rule)) == 0


def test_table_writer_paper_layout(tmp_path):
    from giant_experiments.evaluation.runner import cell_row

    rows = []
    for method, safety in (("nh-orca", False), ("giant", False), ("giant", True)):
        cell = Cell(method, "circle_eval", 10, "truth", safety)
        r = run_episode(Seek(), EpisodeSpec("circle_eval", 10, 0, "truth", max_time_s=30.0))
        ep = {"seed": 0, "records": [x.to_dict() for x in r.records]}
        row = cell_row(method, "circle_eval", 10, "truth", "paper", 0, [ep], "fp", safety)
        assert row["success_rate"] == r.summary["success_rate"]    # unchanged by the CI
        save_cell(tmp_path, cell, row)
        assert load_cell(tmp_path, cell, 1) == row
        assert load_cell(tmp_path, cell, 2) is None     # other episode count: rerun
        rows.append(row)
    md = write_table(tmp_path, rows).read_text()
    assert "| success | nh-orca |" in md and "| success | paper GIANT | 100 | 100 | 95 |" in md
    alone, safety = md.index("## The methods alone"), md.index("## With the safety layer")
    assert alone < md.index("| success | giant | ") < safety < md.rindex("| success | giant | ")
    assert md.count("paper GIANT") == 4                  # only in the block of the methods alone
    assert "Circle (r 7.5 m) 10" in md and "Random (8 obst.) 40" in md
    assert "## Ablation" in md and "bootstrap over episodes" in md
    table = json.loads((tmp_path / "table.json").read_text())
    assert [(r["method"], r["safety"]) for r in table] == [("nh-orca", False), ("giant", False),
                                                             ("giant", True)]
    for r in table:
        for k in ("success_rate", "collision_rate", "stuck_rate", "extra_time_s",
                  "avg_speed_mps"):
            lo, hi = r[k + "_ci95"]
            assert lo == pytest.approx(r[k]) == pytest.approx(hi)   # one episode: no spread


def test_bootstrap_interval_is_over_episodes_and_seeded():
    """Robots of one episode move together, so the interval is as wide as the episodes'
    spread, not narrowed by the robot count; the same episodes give the same interval."""
    from giant_experiments.evaluation.metrics import RobotRecord, bootstrap_intervals

    def episode(ok: bool, robots: int = 15) -> list:
        return [RobotRecord(SUCCESS if ok else STUCK, 10.0 if ok else 120.0, 8.0, 0.5)] * robots

    eps = [episode(k % 5 != 0) for k in range(30)]          # 24 of 30 episodes succeed
    ci = bootstrap_intervals(eps)
    assert ci == bootstrap_intervals(eps)
    lo, hi = ci["success_rate_ci95"]
    assert lo < 0.8 < hi
    # the binomial interval over episodes (n = 30, p = 0.8) has a half-width of ~0.14;
    # one over 450 independent robots would be ~0.04
    assert 0.2 < hi - lo < 0.36
    assert ci["stuck_rate_ci95"] == pytest.approx([1 - hi, 1 - lo])
    # 1 robot or 15 per episode, moving together: the same interval
    assert bootstrap_intervals([e[:1] for e in eps])["success_rate_ci95"] == [lo, hi]


def test_paired_difference_pairs_episodes_by_seed():
    """The same seed is the same layout for both methods: when one method loses exactly one
    robot more than the other in every episode, however hard the episode, the difference
    is exactly that, with no spread, while each method's own interval is wide."""
    from giant_experiments.evaluation.metrics import bootstrap_intervals, paired_difference

    robots = 15
    rng = np.random.default_rng(3)
    base, worse = {}, {}
    for s in range(10000, 10040):
        ok = int(rng.integers(1, robots + 1))               # episodes of every difficulty
        base[s] = ([RobotRecord(SUCCESS, 20.0, 8.0, 0.5)] * ok
                   + [RobotRecord(STUCK, 120.0, 8.0, 0.0)] * (robots - ok))
        worse[s] = [RobotRecord(COLLISION, 120.0, 8.0, 0.3)] + base[s][1:]
    d, ci, n = paired_difference(worse, base)
    assert n == 40 and d == pytest.approx(-1 / robots)
    assert ci == pytest.approx([-1 / robots, -1 / robots])
    dc, cic, _ = paired_difference(worse, base, "collision_rate")
    assert dc == pytest.approx(1 / robots) and cic == pytest.approx([1 / robots, 1 / robots])
    # unpaired, the two success intervals overlap: they alone could not tell the methods apart
    lo_b, hi_b = bootstrap_intervals(list(base.values()))["success_rate_ci95"]
    lo_w, hi_w = bootstrap_intervals(list(worse.values()))["success_rate_ci95"]
    assert lo_b < hi_w
    # a method against itself: 0, and only the common seeds count
    assert paired_difference(base, base)[:2] == (0.0, [0.0, 0.0])
    assert paired_difference({10000: base[10000]}, base)[2] == 1
    assert paired_difference({1: base[10000]}, base)[2] == 0
    with pytest.raises(ValueError, match="collision_rate"):
        paired_difference(base, base, "extra_time_s")


def test_table_reports_the_ablation_differences(tmp_path):
    """table.md, table_vs_paper.md and ablation.json carry each ablated variant's rate
    minus the full model's, on the same seeds, with its interval."""
    from giant_experiments.evaluation.runner import cell_row
    from giant_experiments.evaluation.table import write_comparison

    def episode(seed: int, collided: int) -> dict:
        recs = ([RobotRecord(COLLISION, 120.0, 8.0, 0.3)] * collided
                + [RobotRecord(SUCCESS, 20.0, 8.0, 0.5)] * (15 - collided))
        return {"seed": seed, "records": [r.to_dict() for r in recs]}

    rows = []
    for method, collided in (("giant", 0), ("giant-no-gp", 3), ("giant-no-gnn", 0)):
        eps = [episode(10000 + k, collided * (k % 2)) for k in range(6)]
        rows.append(cell_row(method, "doorway_eval", 15, "truth", "paper", 10000, eps))
    md = write_table(tmp_path, rows).read_text()
    vs = write_comparison(tmp_path, rows).read_text()
    ab = json.loads((tmp_path / "ablation.json").read_text())
    no_gp = ab["differences"]["giant-no-gp"]
    assert no_gp["versus"] == "giant" and no_gp["episodes"] == 6
    assert no_gp["success_rate"] == pytest.approx(-9 / 90)          # 3 of 15 in 3 of 6 episodes
    assert no_gp["collision_rate"] == pytest.approx(9 / 90)
    lo, hi = no_gp["success_rate_ci95"]
    assert lo < -9 / 90 < hi <= 0.0
    assert ab["differences"]["giant-no-gnn"]["success_rate_ci95"] == [0.0, 0.0]
    assert "giant" not in ab["differences"]
    for text in (md, vs):
        assert "success vs giant (points)" in text and "paired bootstrap" in text
        assert "| giant-no-gp | 6 |" in text and "-10.0 [" in text


def test_seed_splits():
    from giant_experiments.evaluation.splits import (
        DEV_FIRST_SEED,
        TEST_FIRST_SEED,
        check_seeds,
        first_seed,
        refuse_tuning_on_test,
        split_of,
    )

    assert split_of(TEST_FIRST_SEED) == "test" and split_of(DEV_FIRST_SEED - 1) == "test"
    assert split_of(DEV_FIRST_SEED) == "dev" and split_of(0) == "none"
    assert first_seed("dev") == DEV_FIRST_SEED
    check_seeds("test", TEST_FIRST_SEED, 250)
    with pytest.raises(ValueError, match="not in the test split"):
        check_seeds("test", DEV_FIRST_SEED - 5, 10)
    with pytest.raises(ValueError, match="accepted"):
        first_seed("train")
    refuse_tuning_on_test(range(DEV_FIRST_SEED, DEV_FIRST_SEED + 3), "sweep")
    with pytest.raises(ValueError, match="development seeds"):
        refuse_tuning_on_test([DEV_FIRST_SEED, TEST_FIRST_SEED], "sweep")


def test_giant_eval_states_the_rule_and_checks_the_split(capsys):
    from giant_experiments.evaluation import cli

    with pytest.raises(SystemExit) as e:
        cli.main(["--help"])
    assert e.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "TEST split is seeds 10000..99999" in out and "seeds >= 100000" in out
    with pytest.raises(SystemExit) as e:
        cli.main(["--method", "nh-orca", "--split", "dev", "--seed", "10000"])
    assert e.value.code == 2 and "not in the dev split" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        cli.main(["--table", "--seed", "0"])
    assert e.value.code == 2 and "not in the test split" in capsys.readouterr().err


# --------------------------------------------------------------------------- stored references


@pytest.fixture(scope="module")
def reference_model_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("eval_reference")


@pytest.mark.parametrize("index", range(len(eval_reference.CASES)),
                         ids=["-".join(map(str, c[:3])) for c in eval_reference.CASES])
def test_seeded_episode_matches_stored_reference(index, reference_model_dir):
    """Speed work on the harness, the trackers and the policies must not change a result:
    outcomes, step counts and per-step statuses exactly, every time, length, speed and pose
    to eval_reference.RTOL / ATOL (tests/data/eval_reference.json; see
    tests/eval_reference.py for why a tolerance and why this one)."""
    stored = json.loads(eval_reference.DATA.read_text())[index]
    got = eval_reference.run_case(eval_reference.CASES[index], reference_model_dir)
    assert got["case"] == stored["case"]
    assert got["steps"] == stored["steps"]
    assert [r["outcome"] for r in got["records"]] == [r["outcome"] for r in stored["records"]]
    assert got["statuses_sha256"] == stored["statuses_sha256"]
    assert eval_reference.close(got["records"], stored["records"]), got["records"]
    assert eval_reference.close(got["summary"], stored["summary"]), got["summary"]
    assert got["trajectory_rows"] == stored["trajectory_rows"]
    assert eval_reference.poses_close(got["trajectory"], stored["trajectory"])


def test_reference_comparison_tolerates_the_last_bit_only():
    """The comparison the reference test uses: the AVX2/AVX-512 last-bit difference passes,
    a change of behaviour (a pose off by a millimetre, another outcome) does not."""
    close, poses_close = eval_reference.close, eval_reference.poses_close
    assert close({"v": 0.9661957108992583, "o": "success"}, {"v": 0.9661957108992585,
                                                              "o": "success"})
    assert not close({"v": 0.966}, {"v": 0.967})
    assert not close({"o": "success"}, {"o": "stuck"})
    assert not close([1.0, 2.0], [1.0])
    a = np.array([[[1.0, 2.0, np.pi - 1e-12]]])
    b = np.array([[[1.0 + 1e-15, 2.0, -np.pi + 1e-12]]])      # the same heading, wrapped
    assert poses_close(a, b)
    assert not poses_close(a, b + np.array([1e-3, 0.0, 0.0]))


# --------------------------------------------------------------------------- table runner

TINY = {"grid": {"circle_eval": [2, 3]}, "episodes": 2,
        "ablation": {"scenario": "circle_eval", "agents": 3, "episodes": 3,
                     "methods": ["giant", "giant-no-gp"],
                     "paper": {"giant": {"success": 96.7, "stuck": 3.3, "collision": 0.0,
                                         "extra_time": 18.7, "speed": 0.42}}},
        "paper": {"nh-orca": {k: [1.0, 2.0] for k in ("success", "stuck", "collision",
                                                       "extra_time", "speed")},
                  "giant": {k: [3.0, 4.0] for k in ("success", "stuck", "collision",
                                                     "extra_time", "speed")}}}


@pytest.fixture
def tiny_table(monkeypatch):
    """A 1-scenario, 2-count grid; giant-no-gp's model 'missing'; every run_job counted. The
    safety layer is helper code's: here safety=True builds the method with NH-ORCA's
    safety margin doubled, so that a safety cell differs from the method alone."""
    import dataclasses

    from giant_experiments.evaluation import runner, table
    from giant_local_nav.models import ModelError

    monkeypatch.setattr(table, "paper", lambda: TINY)
    monkeypatch.setattr(runner, "paper", lambda: TINY)
    real_make = runner.make_policy

    def make(method, model=None, safety=False):
        if method == "giant-no-gp":
            raise ModelError("no shipped model for variant 'no_gp' (test)")
        policy = real_make(method, model)
        if safety and method == "nh-orca":
            policy.cfg = dataclasses.replace(policy.cfg,
                                             safety_margin_m=2 * policy.cfg.safety_margin_m)
        return policy

    monkeypatch.setattr(runner, "make_policy", make)
    ran = []
    real_run = runner.run_job

    def counted(job):
        ran.append(job)
        return real_run(job)

    monkeypatch.setattr(runner, "run_job", counted)
    return runner, ran


def _run_tiny(runner, out, methods=("nh-orca", "giant"), safety=(False,), **kw):
    kw = {"seed": 0, "gif": True, **kw}
    return runner.run_table(out, list(methods),
                            {"nh-orca": "truth", "giant": "truth", "giant-no-gp": "truth"},
                            noise="paper", workers=1, progress=False, log=lambda m: None,
                            safety=safety, **kw)


def test_table_runner_writes_outputs_and_resumes(tmp_path, tiny_table):
    runner, ran = tiny_table
    rows, problems = _run_tiny(runner, tmp_path)
    # 2 methods x 2 counts, 2 episodes each, except the ablation's giant cell (the grid's
    # circle-3 one): 3 episodes; plus the GIF episode; giant-no-gp is reported, not run.
    assert len(ran) == 4 * 2 + 1 + 1
    assert [(r["method"], r["agents"], r["episodes"], r["safety"]) for r in rows] == [
        ("nh-orca", 2, 2, False), ("nh-orca", 3, 2, False), ("giant", 2, 2, False),
        ("giant", 3, 3, False)]
    assert len(problems) == 1 and problems[0].startswith("giant-no-gp: ModelError")
    md = (tmp_path / "table.md").read_text()
    assert "| success | nh-orca |" in md and "| success | paper GIANT | 3.0 | 4.0 |" in md
    assert "| giant-no-gp | - | n/a |" in md and "- giant-no-gp: ModelError" in md
    assert "| paper giant | 250 | 96.7 | 3.3 / 0.0 | 18.7 | 0.42 |" in md
    vs = (tmp_path / "table_vs_paper.md").read_text()
    ok, ci = rows[0]["success_rate"], rows[0]["success_rate_ci95"]
    assert (f"| nh-orca | **{100 * ok:.1f} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]** (1.0) |"
            in vs)
    assert "| drl-nav | **n/a** (-) | **n/a** (-) |" in vs
    assert "Only the first block, **the methods alone**, is comparable with the paper" in vs
    table = json.loads((tmp_path / "table.json").read_text())
    assert [(r["agents"], r["safety"]) for r in table] == [(2, False), (3, False)] * 2
    assert (tmp_path / "bars_circle_eval.png").stat().st_size > 0
    assert (tmp_path / "circle_eval.gif").read_bytes()[:3] == b"GIF"
    # seeded: every cell's aggregate is what its episodes give
    assert [x["seed"] for x in rows[1]["episode_records"]] == [0, 1]
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["episodes_run"] == len(ran) and run["cells_reused"] == 0 and run["complete"]
    assert run["workers"] == 1 and run["wall_s"] > 0 and run["provenance"]["cpu_model"]
    # restarted with the same arguments: nothing to run, same rows
    ran.clear()
    again, _ = _run_tiny(runner, tmp_path)
    assert ran == [] and again == rows
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["episodes_run"] == 0 and run["cells_reused"] == len(again) == 4
    # fewer episodes: served by the stored cells, nothing runs
    fewer, _ = _run_tiny(runner, tmp_path, episodes=1, ablation_episodes=1)
    assert ran == [] and [r["episodes"] for r in fewer] == [1] * 4
    assert fewer[0]["success_rate"] == aggregate([RobotRecord(**d) for d in rows[0][
        "episode_records"][0]["records"]])["success_rate"]
    # another first seed: every cell runs again
    rows3, _ = runner.run_table(tmp_path, ["nh-orca"], {"nh-orca": "truth"}, episodes=2, seed=5,
                                noise="paper", workers=1, gif=False, progress=False,
                                log=lambda m: None, safety=(False,))
    assert len(ran) == 4 and [r["seed"] for r in rows3] == [5, 5]


def test_table_has_both_blocks(tmp_path, tiny_table):
    """Every grid cell once with the method alone and once behind the safety layer; the
    safety cells are their own cells (stored apart, rerun apart) and say so."""
    runner, ran = tiny_table
    rows, _ = _run_tiny(runner, tmp_path, methods=("nh-orca",), safety=(False, True), gif=False)
    assert [(r["agents"], r["safety"]) for r in rows] == [(2, False), (3, False), (2, True),
                                                           (3, True)]
    assert len(ran) == 8 and sum(j.spec.safety for j in ran) == 4
    assert (tmp_path / "cells" / "nh-orca__circle_eval__2__truth__safety.json").is_file()
    assert rows[0]["fingerprint"] != rows[2]["fingerprint"]
    vs = (tmp_path / "table_vs_paper.md").read_text()
    assert vs.index("# The methods alone") < vs.index("# With the safety layer (ours")
    block2 = vs[vs.index("# With the safety layer"):vs.index("## Ablation")]
    assert "(1.0)" not in block2                    # no paper figures beside our layer
    ran.clear()
    only_off, _ = _run_tiny(runner, tmp_path, methods=("nh-orca",), gif=False)
    assert ran == [] and all(not r["safety"] for r in only_off)


def test_table_runner_resumes_an_interrupted_cell(tmp_path, tiny_table, monkeypatch):
    runner, ran = tiny_table
    real_jobs = runner.run_jobs

    def interrupted(jobs, workers):
        it = real_jobs(jobs, workers)
        yield next(it)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_jobs", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _run_tiny(runner, tmp_path, methods=("nh-orca",), gif=False)
    first = ran[0]
    partial = json.loads((tmp_path / "cells" / f"{first.key}.partial.json").read_text())
    assert [e["seed"] for e in partial["episodes"]] == [first.spec.seed]
    monkeypatch.setattr(runner, "run_jobs", real_jobs)
    ran.clear()
    rows, problems = _run_tiny(runner, tmp_path, methods=("nh-orca",), gif=False)
    assert len(ran) == 3 and (first.key, first.spec.seed) not in {(j.key, j.spec.seed)
                                                                    for j in ran}
    assert [r["episodes"] for r in rows] == [2, 2] and problems == []
    assert not list((tmp_path / "cells").glob("*.partial.json"))
    # the resumed cell equals one run in one go
    fresh, _ = _run_tiny(runner, tmp_path / "fresh", methods=("nh-orca",), gif=False)
    own = ("episode_records", "provenance")       # provenance: which runs, when
    strip = [{k: v for k, v in r.items() if k not in own} for r in rows]
    assert strip == [{k: v for k, v in r.items() if k not in own} for r in fresh]


def test_run_jobs_on_two_workers_gives_the_same_results():
    from giant_experiments.evaluation.runner import Job, run_jobs

    jobs = [Job("c", "nh-orca", None, EpisodeSpec("circle_eval", 3, s, "truth",
                                                  max_time_s=10.0)) for s in range(3)]
    one = sorted(run_jobs(jobs, 1), key=lambda r: r["seed"])
    two = sorted(run_jobs(jobs, 2), key=lambda r: r["seed"])
    for a, b in zip(one, two, strict=True):
        assert a["records"] == b["records"] and a["seed"] == b["seed"]


# --------------------------------------------------------------------------- harness shortcuts


class Recorder(Seek):
    """Seek, remembering the neighbour lists and activity it was given."""

    def __init__(self, uses_neighbours=True):
        self.uses_neighbours = uses_neighbours
        self.seen = []

    def act(self, s):
        self.seen.append(([len(n) for n in s.neighbours], s.active.copy()))
        return super().act(s)


def test_policy_that_ignores_neighbours_gets_no_trackers(monkeypatch):
    from giant_experiments.evaluation import harness

    def forbidden(*a, **k):
        raise AssertionError("trackers built for a policy that ignores neighbours")

    monkeypatch.setattr(harness, "TrackerNeighbours", forbidden)
    pol = Recorder(uses_neighbours=False)
    run_episode(pol, EpisodeSpec("circle_eval", 4, 0, "tracker", max_time_s=2.0))
    assert pol.seen and all(c == [0, 0, 0, 0] for c, _ in pol.seen)


def test_finished_robots_trackers_stop(monkeypatch):
    """A robot that arrived or collided gets an empty neighbour list and its tracker is not
    stepped any more; the others' trackers still run."""
    from giant_tracker.batch import TrackerBatch

    steps = []
    real = TrackerBatch.step

    def count(self, *a, **k):
        res = real(self, *a, **k)
        steps.extend(res.rows.tolist())     # the robots whose trackers were stepped
        return res

    monkeypatch.setattr(TrackerBatch, "step", count)
    pol = Recorder()
    res = run_episode(pol, EpisodeSpec("doorway_eval", 5, 3, "tracker", max_time_s=30.0))
    finished = [k for k, (_, active) in enumerate(pol.seen) if not active.all()]
    assert finished, "no robot finished early in this seeded episode; pick another seed"
    active_steps = sum(int(a.sum()) for _, a in pol.seen)
    assert len(steps) == active_steps < len(pol.seen) * 5
    for counts, active in pol.seen:
        assert all(c == 0 for c, a in zip(counts, active, strict=True) if not a)
    assert res.summary["robots"] == 5


def test_bench_eval_reports_missing_models(monkeypatch):
    from giant_bringup.bench import eval as bench_eval

    monkeypatch.setenv("GIANT_BENCH_EVAL_TABLE", "0")
    monkeypatch.setattr(bench_eval, "unavailable",
                        lambda m: "ModelError: not trained yet" if m == "giant-no-gp" else None)
    monkeypatch.setattr(bench_eval, "circle40",
                        lambda m: (61.0 if m == "giant" else 2.0, 1.0, 1200))
    monkeypatch.setattr(bench_eval, "stand_still_circle40", lambda: (3.0, 2.0))
    out = bench_eval.run()["eval"]
    assert out["missing"] == {"giant-no-gp": "ModelError: not trained yet"}
    assert "giant-no-gp" not in out["episode_s_circle40"]
    assert set(out["episode_s_circle40"]) == set(bench_eval.methods()) - {"giant-no-gp"}
    assert out["episode_target_met"] is False and "table" not in out


def test_stand_still_policy_keeps_every_robot_active_to_the_limit():
    from giant_bringup.bench.eval import StandStill

    res = run_episode(StandStill(), EpisodeSpec("circle_eval", 3, 0, "truth", max_time_s=1.0),
                      record=True)
    assert len(res.trajectory) == 11 and (res.statuses[-1] == ACTIVE).all()
    assert [r.outcome for r in res.records] == [STUCK] * 3


def test_cell_fingerprint_covers_everything_a_result_depends_on(tmp_path, monkeypatch):
    """A stored cell is reused only under the same method configuration (safety settings
    included), model file, episode rules, scenario file, generator code and evaluation
    version: changing any one of them changes the fingerprint, changing none does not."""
    import dataclasses
    import types

    from giant_experiments.evaluation import runner

    cell = Cell("nh-orca", "corridor_eval", 8, "truth")

    def fp(c=cell, seed=0, safety=False):
        return runner.digest(runner.cell_fingerprint(
            runner.method_fingerprint(c.method, None, safety, c.neighbours), c, seed))

    base = fp()
    assert base == fp()
    assert base != fp(Cell("nh-orca", "corridor_eval", 12, "truth"))
    assert base != fp(Cell("nh-orca", "random_eval", 8, "truth"))
    assert base != fp(seed=1)                                      # another layout
    whole = runner.method_fingerprint("nh-orca")
    assert whole["policy"]["cfg"]["safety_margin_m"] > 0           # the resolved config
    assert "cost_weight=" in whole["protocol"] and "replan=" in whole["protocol"]
    real_make = runner.make_policy

    def changed(field, factor):
        def make(method, model=None, safety=False):
            p = real_make(method, model)
            p.cfg = dataclasses.replace(p.cfg, **{field: factor * getattr(p.cfg, field)})
            return p
        return make

    for field in ("safety_margin_m", "neighbor_dist_m"):           # any parameter it reads
        with monkeypatch.context() as m:
            m.setattr(runner, "make_policy", changed(field, 1.5))
            assert fp() != base
    with monkeypatch.context() as m:                               # the safety switch
        m.setattr(runner, "make_policy", lambda method, model=None, safety=False:
                  real_make(method, model))
        assert fp(safety=True) != base
    with monkeypatch.context() as m:                               # the episode rules
        m.setattr(runner, "protocol", lambda: "plan=other")
        assert fp() != base
    with monkeypatch.context() as m:
        m.setattr(runner, "EVALUATION_VERSION", runner.EVALUATION_VERSION + 1)
        assert fp() != base
    scenario = tmp_path / "corridor_eval.yaml"                     # the scenario file
    scenario.write_text(runner.scenario_file("corridor_eval").read_text() + "# edited\n")
    with monkeypatch.context() as m:
        m.setattr(runner, "scenario_file", lambda name: scenario)
        assert fp() != base
    with monkeypatch.context() as m:                               # the generator code
        m.setattr(runner, "GENERATOR_MODULES", ("giant_sim.scenarios",))
        assert fp() != base
    model = tmp_path / "model.onnx"                                # the model file
    model.write_bytes(b"one")
    fake = types.SimpleNamespace(path=str(model), name="fake")
    with monkeypatch.context() as m:
        m.setattr(runner, "make_policy", lambda method, model=None, safety=False: fake)
        one = fp()
        model.write_bytes(b"two")
        assert fp() != one
    assert fp() == base                                           # and back: reused


def test_changed_fingerprint_reruns_a_stored_cell(tmp_path, tiny_table, monkeypatch):
    runner, ran = tiny_table
    _run_tiny(runner, tmp_path, methods=("nh-orca",), gif=False)
    assert len(ran) == 4
    ran.clear()
    _run_tiny(runner, tmp_path, methods=("nh-orca",), gif=False)
    assert ran == []
    monkeypatch.setattr(runner, "EVALUATION_VERSION", runner.EVALUATION_VERSION + 1)
    _run_tiny(runner, tmp_path, methods=("nh-orca",), gif=False)
    assert len(ran) == 4


def test_publish_only_writes_the_stored_cells_and_runs_nothing(tmp_path, tiny_table):
    """``run=False`` (giant_eval --table --publish-only): the tables show exactly the cells
    already stored, the missing ones are reported incomplete, no episode runs."""
    runner, ran = tiny_table
    _run_tiny(runner, tmp_path, methods=("nh-orca",), gif=False)
    ran.clear()
    rows, problems = _run_tiny(runner, tmp_path, methods=("nh-orca", "giant"), gif=False,
                               run=False)
    assert ran == []
    assert [(r["method"], r["agents"]) for r in rows] == [("nh-orca", 2), ("nh-orca", 3)]
    assert sorted(p for p in problems if p.endswith("incomplete")) == [
        "giant__circle_eval__2__truth: incomplete", "giant__circle_eval__3__truth: incomplete"]
    table = json.loads((tmp_path / "table.json").read_text())
    assert [r["method"] for r in table] == ["nh-orca", "nh-orca"]
    assert "| success | giant |" not in (tmp_path / "table.md").read_text()   # no cell yet


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]


def test_evaluation_workers_run_one_blas_thread():
    """Each evaluation worker takes a core; OpenBLAS threads on top of that oversubscribe the
    machine (GA3C-CADRL's episodes ran about 4x slower that way)."""
    from concurrent.futures import ProcessPoolExecutor

    from giant_experiments.evaluation.runner import one_blas_thread

    with ProcessPoolExecutor(1, initializer=one_blas_thread) as pool:
        inside = pool.submit(_blas_threads).result()
    assert inside and all(n == 1 for n in inside)

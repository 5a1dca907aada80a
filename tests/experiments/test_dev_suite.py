"""The development suite (config/dev_suite.yaml) and giant_curve's comparison of runs."""

import csv
import json

import pytest
from giant_experiments.evaluation import splits
from giant_experiments.training import curve, dev_suite
from giant_experiments.training.config import load_train_config
from giant_experiments.training.dev_suite import (
    DevCell,
    DevSuite,
    evaluate,
    load_dev_suite,
    meets_target,
)
from giant_local_nav.models import shipped_model
from giant_sim.scenarios import load_scenario

from giant_common.config import ConfigError, config_dir

GOOD_CELLS = [{"scenario": "circle_eval", "agents": 2, "episodes": 2},
              {"scenario": "doorway_eval", "agents": 3, "episodes": 1}]


def write_suite(tmp_path, **overrides):
    import yaml

    doc = {"seed": 100000, "neighbours": "truth", "noise": "paper", "workers": 1,
           "cells": GOOD_CELLS, **overrides}
    path = tmp_path / "dev_suite.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_shipped_suite_is_development_only_and_every_episode_lays_out():
    suite = load_dev_suite()
    seeds = suite.seeds()
    assert all(splits.split_of(s) == "dev" for s in seeds) and seeds[-1] < splits.TRAIN_MIN_SEED
    assert suite.neighbours == "truth" and suite.noise == "paper"
    names = {c.scenario for c in suite.cells}
    assert {"doorway_eval", "corridor_eval", "circle_eval", "random_eval"} <= names
    # layouts no training world uses: dev-only scenario files
    new = {n for n in names if n.startswith("dev_")}
    assert len(new) >= 3
    for recipe in ("train.yaml", "train_paper.yaml", "train_drl_nav.yaml"):
        assert not new & set(load_train_config(config_dir() / recipe).env.scenarios), recipe
    for c in suite.cells:         # a cell that cannot be laid out would fail mid-training
        for k in range(c.episodes):
            assert load_scenario(c.scenario, agents=c.agents, seed=suite.seed + k).n == c.agents


@pytest.mark.parametrize("seed,episodes,words", [
    (splits.TEST_FIRST_SEED, 2, "development seeds only"),               # the test split
    (splits.DEV_FIRST_SEED - 1, 2, "development seeds only"),           # one test seed
    (5, 2, "development seeds only"),                                   # pre-split seeds
    (splits.TRAIN_MIN_SEED - 1, 2, "training layouts"),                 # runs into training
])
def test_suite_refuses_seeds_outside_the_dev_split(tmp_path, seed, episodes, words):
    cells = [{"scenario": "circle_eval", "agents": 2, "episodes": episodes}]
    with pytest.raises(ConfigError, match=r"parameter 'seed'") as e:
        load_dev_suite(write_suite(tmp_path, seed=seed, cells=cells))
    assert words in str(e.value) and str(tmp_path) in str(e.value)


def test_suite_last_dev_seed_is_accepted(tmp_path):
    cells = [{"scenario": "circle_eval", "agents": 2, "episodes": 2}]
    suite = load_dev_suite(write_suite(tmp_path, seed=splits.TRAIN_MIN_SEED - 2, cells=cells))
    assert list(suite.seeds()) == [splits.TRAIN_MIN_SEED - 2, splits.TRAIN_MIN_SEED - 1]


@pytest.mark.parametrize("overrides,pattern", [
    ({"neighbours": "lidar"}, r"'neighbours' must be one of \['tracker', 'truth'\]"),
    ({"noise": "loud"}, r"'noise' must be one of \['paper', 'none'\]"),
    ({"workers": 0}, r"'workers' must be an integer >= 1"),
    ({"collision_weight": -1.0}, r"'collision_weight'"),
    ({"worker": 2}, r"unknown parameter.*'worker'"),
    ({"cells": []}, r"'cells' must be a non-empty list"),
    ({"cells": [GOOD_CELLS[0], {**GOOD_CELLS[1], "agents": 0}]},
     r"cells\[1\]: parameter 'agents' must be an integer >= 1"),
    ({"cells": [{"scenario": "circle_eval", "agents": 2}]},
     r"cells\[0\]: parameter 'episodes' is missing"),
    ({"cells": [{"scenario": "nowhere", "agents": 2, "episodes": 1}]},
     r"'cells\[0\]\.scenario' must be one of \[.*'doorway_eval'"),
    ({"cells": [GOOD_CELLS[0], GOOD_CELLS[0]]}, r"'cells' must be cells with distinct"),
    ({"cells": [{"scenario": "circle_eval", "agents": 500, "episodes": 1}]},
     r"cells\[0\] \(circle_eval, agents 500\) cannot be laid out"),
])
def test_bad_suite_values_are_config_errors_naming_the_key(tmp_path, overrides, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_dev_suite(write_suite(tmp_path, **overrides))


def test_evaluate_matches_the_runner_and_refuses_test_seeds():
    """The suite's per-cell rates are the runner's for the same episodes; the overall rates
    pool every robot; the score is success - weight x collision."""
    from giant_experiments.evaluation.runner import run_cell

    model = shipped_model("giant")
    suite = DevSuite(workers=1, collision_weight=2.0,
                     cells=[DevCell("circle_eval", 3, 2), DevCell("random_eval", 3, 1)])
    res = evaluate(model, "giant", suite)
    robots, succ, coll = 0, 0.0, 0.0
    for cell, c in zip(res["cells"], suite.cells, strict=True):
        ref = run_cell("giant", str(model), c.scenario, c.agents, c.episodes, suite.seed,
                       "truth", "paper", 1, progress=False)
        for k in ("success_rate", "collision_rate", "stuck_rate", "success_rate_ci95"):
            assert cell[k] == pytest.approx(ref[k], abs=1e-12), k
        robots += ref["robots"]
        succ += ref["success_rate"] * ref["robots"]
        coll += ref["collision_rate"] * ref["robots"]
    o = res["overall"]
    assert o["robots"] == robots == 3 * 2 + 3
    assert o["success_rate"] == pytest.approx(succ / robots)
    assert res["score"] == pytest.approx(o["success_rate"] - 2.0 * o["collision_rate"])
    suite.seed = splits.TEST_FIRST_SEED          # changed after its checks: still refused
    with pytest.raises(ValueError, match="development seeds only"):
        evaluate(model, "giant", suite)


def test_generalisation_suite_uses_layouts_nothing_else_uses():
    """config/generalisation.yaml: development seeds no other suite draws, scenarios that no
    training recipe, dev-suite cell or table cell uses, the tracker as neighbours."""
    from giant_experiments.evaluation.table import paper

    gen = load_dev_suite(config_dir() / "generalisation.yaml")
    dev = load_dev_suite()
    assert not set(gen.seeds()) & set(dev.seeds())
    assert all(splits.split_of(s) == "dev" for s in gen.seeds())
    assert gen.neighbours == "tracker" and (gen.success_min, gen.collision_max) == (0.9, 0.02)
    names = {c.scenario for c in gen.cells}
    used = {c.scenario for c in dev.cells} | set(json.dumps(paper()).split('"'))
    for recipe in ("train.yaml", "train_paper.yaml", "train_drl_nav.yaml"):
        used |= set(load_train_config(config_dir() / recipe).env.scenarios)
    assert len(names) >= 5 and not names & used
    assert max(c.agents for c in gen.cells) > load_train_config().env.max_robots


def test_target_rule_boundaries():
    suite = DevSuite(workers=1, success_min=0.9, collision_max=0.02,
                     cells=[DevCell("circle_eval", 2, 1)])
    assert meets_target({"success_rate": 0.9, "collision_rate": 0.02}, suite)
    assert not meets_target({"success_rate": 0.899, "collision_rate": 0.0}, suite)
    assert not meets_target({"success_rate": 1.0, "collision_rate": 0.021}, suite)


def test_giant_eval_suite_reports_each_cell_against_the_target(tmp_path, capsys, monkeypatch):
    """giant_eval --suite: the rows are dev_suite.evaluate_method's (the runner's), each
    judged against the file's target; exit 0 when every cell meets it, 1 when one misses,
    2 for a bad file."""
    from giant_experiments.evaluation.cli import main
    from giant_experiments.evaluation.runner import run_cell

    cells = [{"scenario": "circle_eval", "agents": 3, "episodes": 2}]
    out = tmp_path / "g.json"
    assert main(["--method", "nh-orca", "--suite", str(write_suite(tmp_path, cells=cells)),
                 "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    ref = run_cell("nh-orca", None, "circle_eval", 3, 2, 100000, "truth", "paper", 1,
                   progress=False)
    (cell,) = res["cells"]
    assert cell["success_rate"] == pytest.approx(ref["success_rate"], abs=1e-12)
    assert cell["meets_target"] and res["provenance"]["cpu_model"]
    assert "circle_eval_3" in capsys.readouterr().out
    # a cell that misses the target makes the exit code 1
    def missing(*a, **k):
        return {**res, "cells": [{**cell, "meets_target": False}]}

    monkeypatch.setattr(dev_suite, "evaluate_method", missing)
    assert main(["--method", "nh-orca", "--suite", str(write_suite(tmp_path, cells=cells))]) == 1
    assert "MISSED" in capsys.readouterr().out
    monkeypatch.undo()
    assert main(["--method", "nh-orca", "--suite", str(write_suite(tmp_path, seed=5))]) == 2
    assert "development seeds only" in capsys.readouterr().err


def test_giant_eval_suite_command_line_wins_over_the_file(tmp_path, capsys, monkeypatch):
    """--neighbours and --noise on the command line override the suite file's (a file that
    says truth, run with --neighbours tracker, runs the tracker's episodes); --seed,
    --episodes and --split, which the file fixes, are refused with exit 2."""
    from giant_experiments.evaluation.cli import main

    ran = []
    real_run_jobs = dev_suite.run_jobs

    def spy(jobs, workers):
        ran.extend(jobs)
        return real_run_jobs(jobs, workers)

    monkeypatch.setattr(dev_suite, "run_jobs", spy)
    cells = [{"scenario": "circle_eval", "agents": 3, "episodes": 1}]
    path = str(write_suite(tmp_path, cells=cells))
    out = tmp_path / "g.json"
    assert main(["--method", "nh-orca", "--suite", path, "--neighbours", "tracker",
                 "--noise", "none", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert (res["neighbours"], res["noise"]) == ("tracker", "none")
    assert [(j.spec.neighbours, j.spec.noise) for j in ran] == [("tracker", "none")]
    ran.clear()
    assert main(["--method", "nh-orca", "--suite", path]) == 0     # the file's own
    assert [(j.spec.neighbours, j.spec.noise) for j in ran] == [("truth", "paper")]
    for extra in (["--seed", "100005"], ["--episodes", "3"], ["--split", "dev"]):
        with pytest.raises(SystemExit) as e:
            main(["--method", "nh-orca", "--suite", path, *extra])
        assert e.value.code == 2
        assert "from the suite file" in capsys.readouterr().err


# --------------------------------------------------------------------------- giant_curve
def write_curve(run_dir, points):
    run_dir.mkdir(parents=True)
    rows = [{"update": 10 * (k + 1), "stage": "ppo", "robot_steps": 1000 * (k + 1),
             "wall_h": t, "eval_s": 100.0, "score": s - 0.1, "success": s, "collision": 0.05,
             "stuck": 0.95 - s, "success_doorway_eval_15": s / 2}
            for k, (t, s) in enumerate(points)]
    (run_dir / curve.DEV_CURVE).write_text(curve.curve_text(rows))
    return run_dir


def test_above_at_every_hour_checks_the_other_runs_snapshot_times_too():
    first = [{"wall_h": 1.0, "success": 0.5}, {"wall_h": 2.0, "success": 0.9}]
    # above at both of first's times (0.5 > 0.4, 0.9 > 0.8) but not at 1.5 h, where first's
    # curve reads 0.7 and second measured 0.75
    second = [{"wall_h": 1.0, "success": 0.4}, {"wall_h": 1.5, "success": 0.75},
              {"wall_h": 2.0, "success": 0.8}]
    r = curve.compare(first, second)
    assert r["above"] is False and r["times_h"] == [1.0, 1.5, 2.0]
    assert r["min_margin"] == pytest.approx(-0.05) and r["min_margin_at_h"] == 1.5
    second[1]["success"] = 0.65
    assert curve.compare(first, second)["above"] is True
    # only the hours both cover count: second's 0.95 at 3 h is past first's last snapshot
    r = curve.compare(first, [*second, {"wall_h": 3.0, "success": 0.95}])
    assert r["above"] is True and r["times_h"][-1] == 2.0
    # no common hours: no verdict
    assert curve.compare(first, [{"wall_h": 2.5, "success": 0.1}])["above"] is None


@pytest.mark.parametrize("second_at_1_5,above", [(0.6, True), (0.75, False)])
def test_giant_curve_merges_plots_and_says_whether_first_is_above(tmp_path, capsys,
                                                                    second_at_1_5, above):
    a = write_curve(tmp_path / "shipped", [(0.5, 0.5), (1.0, 0.6), (1.5, 0.7), (2.0, 0.8)])
    b = write_curve(tmp_path / "paper", [(0.52, 0.4), (1.02, 0.5), (1.52, second_at_1_5),
                                         (2.6, 0.65)])
    out = tmp_path / "curves" / "ship_vs_paper"
    assert curve.main([str(a), str(b), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert ("is above" if above else "is NOT above") in printed
    result = json.loads((tmp_path / "curves" / "ship_vs_paper.json").read_text())
    cmp = result["comparison"]
    assert (cmp["first"], cmp["second"], cmp["above"]) == ("shipped", "paper", above)
    assert cmp["times_h"][0] == 0.52 and cmp["times_h"][-1] == 2.0
    assert {"cpu_model", "git_commit", "date"} <= set(result["provenance"])
    with (tmp_path / "curves" / "ship_vs_paper.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["label"] for r in rows] == ["shipped"] * 4 + ["paper"] * 4
    assert rows[5]["success"] == "0.5" and rows[5]["success_doorway_eval_15"] == "0.25"
    assert (tmp_path / "curves" / "ship_vs_paper.png").stat().st_size > 0


def test_giant_curve_bad_input_exits_2(tmp_path, capsys):
    a = write_curve(tmp_path / "a", [(0.5, 0.5)])
    assert curve.main([str(a), str(tmp_path / "missing"), "--out", str(tmp_path / "x")]) == 2
    assert "dev_curve.csv not found" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        curve.main([str(a), str(a), "--out", str(tmp_path / "x"), "--label", "one"])
    assert e.value.code == 2
    assert "--label given 1 times for 2 runs" in capsys.readouterr().err

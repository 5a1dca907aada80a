"""Every writer of results stamps what it writes (giant_common.provenance.stamp)."""

from __future__ import annotations

import json

from giant_bringup.bench import cli
from giant_bringup.stack.results import write_results
from giant_common.provenance import cpu_info

STAMP_KEYS = {"cpu_model", "cpu_flags", "logical_cores", "load_average", "date", "git_commit",
              "versions", "command"}


class _Section:
    """A stand-in for a ``giant_bench.sections`` entry point."""

    def __init__(self, figures: dict):
        self.figures = figures

    def load(self):
        return lambda: self.figures


def test_giant_bench_json_is_stamped(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "sections", lambda: {"fake": _Section({"fake": {"x_s": 1.5}})})
    out = tmp_path / "bench" / "bench.json"
    assert cli.main(["fake", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == doc          # stdout keeps the same JSON
    assert doc["fake"] == {"x_s": 1.5}
    assert set(doc["provenance"]) == STAMP_KEYS
    assert doc["provenance"]["cpu_model"] == cpu_info()[0]
    assert doc["provenance"]["command"] == f"giant_bench fake --json {out}"


def test_bringup_results_are_stamped(tmp_path):
    doc = {"tool": "giant_bringup", "metrics": {"success_rate": 1.0}}
    path = write_results(tmp_path / "run.json", doc)
    written = json.loads(path.read_text())
    assert written["metrics"] == doc["metrics"] and "provenance" not in doc
    assert set(written["provenance"]) == STAMP_KEYS


def test_eval_rows_and_table_json_carry_the_stamps_of_their_episodes(tmp_path):
    from giant_experiments.evaluation.harness import EpisodeSpec
    from giant_experiments.evaluation.runner import Job, cell_row, run_jobs
    from giant_experiments.evaluation.table import write_table

    jobs = [Job("c", "nh-orca", None, EpisodeSpec("circle_eval", 2, s, "truth", max_time_s=5.0))
            for s in range(2)]
    episodes = list(run_jobs(jobs, 1))
    assert set(episodes[0]["provenance"]) == STAMP_KEYS
    assert episodes[0]["provenance"] == episodes[1]["provenance"]     # one stamp per run
    older = {**episodes[0]["provenance"], "git_commit": "0000000"}     # a resumed cell's
    unstamped = {k: v for k, v in episodes[1].items() if k != "provenance"}
    for eps, want in (([episodes[1], episodes[0]], [episodes[0]["provenance"]]),
                      ([{**episodes[0], "provenance": older}, episodes[1]],
                       [older, episodes[1]["provenance"]]),
                      ([episodes[0], unstamped], [episodes[0]["provenance"], None])):
        row = cell_row("nh-orca", "circle_eval", 2, "truth", "paper", 0, eps, "fp", False)
        assert row["provenance"] == want
    write_table(tmp_path, [row])
    table = json.loads((tmp_path / "table.json").read_text())
    assert table[0]["provenance"] == row["provenance"]


def test_training_runs_and_model_card_are_stamped(tmp_path):
    from giant_experiments.training.train import main

    out, tiny = tmp_path / "run", ["--no-progress", "--max-updates", "1", "--set", "env.worlds=2",
                                   "--set", "env.max_robots=4", "--set", "bc.robot_steps=0",
                                   "--set", "ppo.rollout_steps=4", "--set", "ppo.minibatch=16",
                                   "--set", "ppo.epochs=1", "--set", "threads=1"]
    assert main(["--output-dir", str(out), *tiny]) == 0
    assert main(["--output-dir", str(out), "--resume", "--no-progress", "--max-updates", "1"]) == 0
    runs = [json.loads(line) for line in (out / "provenance.jsonl").read_text().splitlines()]
    assert [r["from_update"] for r in runs] == [0, 1]           # one stamp per start / resume
    assert all(set(r) >= STAMP_KEYS for r in runs)
    assert main(["--output-dir", str(out), "--export-only", str(tmp_path / "export")]) == 0
    card = (tmp_path / "export" / "giant.md").read_text()
    block = card.split("## Provenance of this card", 1)[1].split("```json", 1)[1].split("```")[0]
    assert set(json.loads(block)) == STAMP_KEYS

"""giant_train's dev-suite snapshots: when they are taken, which one is kept and shipped, and
that the bookkeeping survives a checkpoint and a Ctrl-C (the evaluation itself is faked)."""

import csv
import hashlib
import os
import signal
import time
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from giant_common.provenance import stamp  # noqa: E402
from giant_experiments.training import dev_suite  # noqa: E402
from giant_experiments.training.checkpoint import load_checkpoint  # noqa: E402
from giant_experiments.training.config import from_dict  # noqa: E402
from giant_experiments.training.train import Trainer, card_status, export  # noqa: E402

SUITE = dev_suite.DevSuite(workers=1, cells=[dev_suite.DevCell("circle_eval", 2, 1)])
CPU = torch.device("cpu")
STEP_S = 10.0       # the scripted training clock: 10 s per update
EVERY_S = 25.0


def config(out, **top):
    scenarios = ("random", "circle", "plus", "doorway", "room", "hallway")
    return from_dict({"seed": 3, "threads": 1, "output_dir": str(out),
                      "env": {"worlds": 2, "max_robots": 4, "scenarios": list(scenarios),
                              "robots": {n: [2, 4] for n in scenarios}},
                      "bc": {"robot_steps": 20, "rollout_steps": 4, "minibatch": 16},
                      "ppo": {"rollout_steps": 4, "minibatch": 16, "epochs": 1,
                              "critic_warmup_updates": 1, "robot_steps": 1e9},
                      "checkpoint_every": 4, **top})


class Clocked(Trainer):
    """Training wall time on a script (STEP_S per update), so the snapshot times are exact."""

    def step(self):
        row = super().step()
        self.state["wall_s"] = STEP_S * self.state["update"]
        return row


class FakeEvaluate:
    """Scripted scores in call order; remembers what it was asked to score."""

    def __init__(self, scores, sleep_s=0.0, interrupt_at=None):
        self.scores, self.sleep_s, self.interrupt_at = list(scores), sleep_s, interrupt_at
        self.calls = []

    def __call__(self, model_path, variant, suite):
        assert suite == SUITE and variant == "giant"     # the suite survives a checkpoint
        self.calls.append(hashlib.sha256(Path(model_path).read_bytes()).hexdigest())
        if len(self.calls) == self.interrupt_at:
            os.kill(os.getpid(), signal.SIGINT)           # Ctrl-C mid-evaluation
            time.sleep(5)
        time.sleep(self.sleep_s)
        s = self.scores[len(self.calls) - 1]
        return {"overall": {"robots": 2, "success_rate": s, "collision_rate": 0.0,
                            "stuck_rate": 1 - s},
                "cells": [{"key": "circle_eval_2", "success_rate": s}], "score": s,
                "score_rule": "scripted", "seeds": [100000, 100000], "neighbours": "truth",
                "noise": "paper", "safety": False}


def expected_snapshots(last_update):
    """Independently of the trainer: an update snapshots when its training time passes a
    multiple of EVERY_S, and the last update always does."""
    ups = [u for u in range(1, last_update + 1)
           if int(STEP_S * u // EVERY_S) > int(STEP_S * (u - 1) // EVERY_S)]
    return ups if ups[-1] == last_update else [*ups, last_update]


def curve_rows(out):
    with (out / "dev_curve.csv").open() as f:
        return list(csv.DictReader(f))


def test_snapshots_at_the_wall_times_best_kept_and_shipped_across_a_resume(tmp_path,
                                                                          monkeypatch):
    out = tmp_path / "run"
    cap_h = 105.0 / 3600                       # the run ends at update 11 (110 s)
    cfg = config(out, snapshot_every_s=EVERY_S, max_wall_h=cap_h)
    fake = FakeEvaluate([0.2, 0.7, 0.4, 0.6, 0.3], sleep_s=0.05)
    monkeypatch.setattr(dev_suite, "evaluate", fake)
    a = Clocked(cfg, out, CPU, suite=SUITE)
    assert a.run(max_updates=6, progress=False) == 0
    assert [int(r["update"]) for r in curve_rows(out)] == [3, 5]
    # a fresh trainer from the checkpoint continues the bookkeeping
    b = Clocked(cfg, out, CPU, suite=SUITE)
    b.restore(load_checkpoint(out / "checkpoint.pt"))
    assert b.state["best"]["update"] == 5 and b.state["next_snapshot_s"] == 75.0
    assert b.run(progress=False) == 0 and b.done() and b.state["update"] == 11
    rows = curve_rows(out)
    assert [int(r["update"]) for r in rows] == expected_snapshots(11) == [3, 5, 8, 10, 11]
    assert [float(r["wall_h"]) for r in rows] == pytest.approx(
        [STEP_S * int(r["update"]) / 3600 for r in rows], abs=1e-4)
    assert [float(r["success"]) for r in rows] == fake.scores
    assert [float(r["success_circle_eval_2"]) for r in rows] == fake.scores
    with (out / "train_log.csv").open() as f:
        stage = {int(r["update"]): r["stage"] for r in csv.DictReader(f)}
    assert [r["stage"] for r in rows] == [stage[int(r["update"])] for r in rows]
    # the best-scoring snapshot (the 2nd, update 5) is the one kept, and the only one
    assert sorted(p.name for p in out.rglob("*.onnx")) == ["best.onnx"]
    assert hashlib.sha256((out / "best.onnx").read_bytes()).hexdigest() == fake.calls[1]
    assert len(set(fake.calls)) == 5                    # five different actors were scored
    assert b.state["best"]["update"] == 5 and '"update": 5' in (out / "best.json").read_text()
    # evaluation time is kept out of the training clock
    assert b.state["wall_s"] == STEP_S * 11 and b.state["eval_s"] >= 5 * 0.05
    # the shipped model is the best snapshot, and the card says so and why the run ended
    export(b, out, tmp_path / "ship", [])
    assert (tmp_path / "ship" / "giant.onnx").read_bytes() == (out / "best.onnx").read_bytes()
    card = (tmp_path / "ship" / "giant.md").read_text()
    assert "best development-split snapshot, update 5" in card
    assert "status: finished: wall-clock cap reached" in card
    assert f"trained on: {stamp()['cpu_model']}" in card      # from the run's provenance.jsonl
    assert "giant_dev_curve.csv" in card and (tmp_path / "ship" / "giant_dev_curve.png").exists()


def test_evaluation_time_is_not_training_time(tmp_path, monkeypatch):
    out = tmp_path / "run"
    fake = FakeEvaluate([0.1, 0.2, 0.3], sleep_s=0.3)
    monkeypatch.setattr(dev_suite, "evaluate", fake)
    tr = Trainer(config(out, snapshot_every_s=1e-6), out, CPU, suite=SUITE)
    t0 = time.perf_counter()
    tr.run(max_updates=3, progress=False)
    elapsed = time.perf_counter() - t0
    assert len(fake.calls) == 3 and tr.state["eval_s"] >= 0.9
    assert tr.state["wall_s"] + tr.state["eval_s"] <= elapsed


def test_the_wall_cap_counts_evaluation_time(tmp_path, monkeypatch):
    """max_wall_h bounds the whole command: with evaluations of 40 s each on the scripted
    10 s updates, a 60 s cap ends the run at update 2 (20 s + 40 s), not at update 6."""
    out = tmp_path / "run"

    def snapshot(self):                  # one scripted 40 s evaluation, at the first update
        first = self.state["last_snapshot_update"] is None
        self.state.update(eval_s=self.state["eval_s"] + (40.0 if first else 0.0),
                          last_snapshot_update=self.state["update"],
                          next_snapshot_s=float("inf"))

    monkeypatch.setattr(Clocked, "snapshot", snapshot)
    tr = Clocked(config(out, snapshot_every_s=STEP_S, max_wall_h=60.0 / 3600), out, CPU,
                 suite=SUITE)
    assert tr.run(progress=False) == 0 and tr.done()
    assert tr.state["update"] == 2 and tr.state["wall_s"] == 2 * STEP_S
    assert "wall-clock cap reached" in card_status(tr.cfg, tr.state)
    # the last evaluation's length is kept free for the final snapshot
    tr.state.update(wall_s=10.0, eval_s=0.0, dev_curve=[{"eval_s": 45.0}])
    assert not tr.done()
    tr.state["dev_curve"] = [{"eval_s": 50.0}]
    assert tr.done()


def test_ctrl_c_during_an_evaluation_saves_and_resume_evaluates_it_again(tmp_path,
                                                                        monkeypatch, capsys):
    out = tmp_path / "run"
    cfg = config(out, snapshot_every_s=EVERY_S)
    monkeypatch.setattr(dev_suite, "evaluate", FakeEvaluate([0.5], interrupt_at=1))
    a = Clocked(cfg, out, CPU, suite=SUITE)
    assert a.run(progress=False) == 130
    assert "abandoning the dev-suite evaluation" in capsys.readouterr().err
    state = load_checkpoint(out / "checkpoint.pt")["state"]
    assert state["update"] == 3 and state["dev_curve"] == [] and state["best"] is None
    assert not list(out.rglob("*.onnx")) and not (out / "dev_curve.csv").exists()
    fake = FakeEvaluate([0.5, 0.6])
    monkeypatch.setattr(dev_suite, "evaluate", fake)
    b = Clocked(cfg, out, CPU, suite=SUITE)
    b.restore(load_checkpoint(out / "checkpoint.pt"))
    assert b.run(max_updates=2, progress=False) == 0
    # the abandoned snapshot is taken first, at the update the checkpoint holds
    assert [int(r["update"]) for r in curve_rows(out)] == [3, 5]
    assert b.state["best"]["update"] == 5

"""Nothing a user asked to save is lost or torn (issue 9): atomic writes under SIGKILL, a
corrupt checkpoint refused end to end, an interrupted ``giant_eval --table`` resumed.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosutil import executable

from giant_common.config import config_dir

SIZE = 24 * 1024 * 1024          # big enough that one write takes a while (fsync included)

WRITER = r"""
import sys, itertools
kind, path, size = sys.argv[1], sys.argv[2], int(sys.argv[3])
if kind == "bytes":
    from giant_common.atomic import write_bytes
    for k in itertools.count():
        write_bytes(path, bytes([k % 251]) * size + b"|%d" % k)
        print(k, flush=True)
else:
    import torch
    from giant_experiments.training.checkpoint import save_checkpoint
    for k in itertools.count():
        g = torch.Generator().manual_seed(k)
        save_checkpoint(path, {"k": k, "blob": torch.rand(size // 4, generator=g)})
        print(k, flush=True)
"""


def _intact(kind: str, path: Path) -> int:
    """The version number of a complete file; raises AssertionError for a torn one."""
    if kind == "bytes":
        raw = path.read_bytes()
        body, _, tail = raw.rpartition(b"|")
        k = int(tail)
        assert len(body) == SIZE and body == bytes([k % 251]) * SIZE, "torn file"
        return k
    import torch
    from giant_experiments.training.checkpoint import load_checkpoint

    ck = load_checkpoint(path)      # CheckpointError if torn
    g = torch.Generator().manual_seed(ck["k"])
    assert torch.equal(ck["blob"], torch.rand(SIZE // 16, generator=g))
    return int(ck["k"])


@pytest.mark.parametrize("kind", ["bytes", "checkpoint"])
def test_writer_killed_mid_write_leaves_the_old_or_the_new_file(tmp_path, kind: str) -> None:
    """SIGKILL a process rewriting a big file in a loop at several moments: the file is
    always one complete version, never a mixture or a truncation."""
    path = tmp_path / "out.bin"
    size = SIZE if kind == "bytes" else SIZE // 4
    rng = np.random.default_rng(9)
    seen = []
    for _ in range(4):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, kind, str(path), str(size)],
                                stdout=subprocess.PIPE, text=True)
        try:
            first = proc.stdout.readline()          # one version is complete on disk
            assert first, "writer died before writing anything"
            time.sleep(float(rng.uniform(0.0, 0.6)))
        finally:
            proc.kill()
            proc.wait(timeout=30)
        seen.append(_intact(kind, path))
    assert all(k >= 0 for k in seen)


def test_resume_refuses_a_corrupt_checkpoint_and_leaves_it_alone(tmp_path) -> None:
    import torch
    from giant_experiments.training.checkpoint import save_checkpoint

    out = tmp_path / "run"
    ck = save_checkpoint(out / "checkpoint.pt", {"state": {"update": 3}, "x": torch.ones(8)})
    raw = bytearray(ck.read_bytes())
    raw[len(raw) // 2] ^= 0x40                       # one flipped bit in the payload
    ck.write_bytes(bytes(raw))
    r = subprocess.run([executable("giant_train"), "--resume", "--output-dir", str(out),
                        "--no-progress", "--set", "env.worlds=2", "--set", "threads=1"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert "corrupt or truncated" in r.stderr and "refusing to load" in r.stderr
    assert ck.read_bytes() == bytes(raw)              # kept for inspection, not overwritten
    assert not (out / "train_log.csv").exists()       # and no training started from scratch


def _tiny_config(tmp_path: Path) -> Path:
    """The workspace config with a two-cell table: doorway 4 robots, circle 2 robots."""
    cfg = tmp_path / "config"
    shutil.copytree(config_dir(), cfg)
    table = yaml.safe_load((cfg / "paper_table.yaml").read_text())
    cols = [(s, a) for s, counts in table["grid"].items() for a in counts]
    keep = [cols.index(("doorway_eval", 5)), cols.index(("circle_eval", 10))]
    table["grid"] = {"doorway_eval": [4], "circle_eval": [2]}
    for method in table["paper"].values():
        for k, v in method.items():
            method[k] = [v[i] for i in keep]
    (cfg / "paper_table.yaml").write_text(yaml.safe_dump(table))
    return cfg


def test_interrupted_table_run_resumes_without_redoing_finished_cells(tmp_path) -> None:
    cfg, out = _tiny_config(tmp_path), tmp_path / "results"
    env = dict(os.environ, GIANT_CONFIG_DIR=str(cfg))
    cmd = [executable("giant_eval"), "--table", "--methods", "nh-orca", "--episodes", "1",
           "--workers", "1", "--safety", "off", "--out", str(out), "--no-gif",
           "--no-progress"]
    cells = out / "cells"

    def finished() -> list[Path]:
        return sorted(p for p in cells.glob("*.json") if not p.name.endswith(".partial.json"))

    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while not finished() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)         # the harshest interruption
    finally:
        proc.wait(timeout=30)
    done = finished()
    assert len(done) == 1, (done, proc.stdout.read().decode()[-2000:])
    first = done[0]
    before = (first.stat().st_ino, first.stat().st_mtime_ns, first.read_bytes())
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert len(finished()) == 2
    assert (first.stat().st_ino, first.stat().st_mtime_ns, first.read_bytes()) == before
    table = (out / "table.md").read_text()
    assert "nh-orca" in table and "n/a" not in table.split("## Ablation")[0]

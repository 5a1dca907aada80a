"""The results stamp: CPU, date, commit, versions and command, against independent sources."""

from __future__ import annotations

import datetime
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from giant_common.provenance import cpu_info, distinct, git_commit, stamp

needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git not installed")


def test_cpu_info_matches_proc_cpuinfo():
    path = Path("/proc/cpuinfo")
    if not path.is_file():
        pytest.skip("no /proc/cpuinfo")
    text = path.read_text()
    m = re.search(r"^model name\s*:\s*(.*)$", text, re.M)
    f = re.search(r"^flags\s*:\s*(.*)$", text, re.M)
    model, flags = cpu_info()
    if m:
        assert model == m.group(1).strip()
    if f:
        present = f.group(1).split()
        assert flags == {k: k in present for k in ("avx2", "avx512f", "amx_bf16")}
    else:
        assert flags is None


def test_cpu_info_of_a_given_file(tmp_path):
    p = tmp_path / "cpuinfo"
    p.write_text("processor\t: 0\nmodel name\t: Test CPU 9000\nflags\t\t: fpu sse avx2 amx_bf16\n\n"
                 "processor\t: 1\nmodel name\t: Other\nflags\t\t: fpu avx512f\n")
    assert cpu_info(p) == ("Test CPU 9000", {"avx2": True, "avx512f": False, "amx_bf16": True})


def test_cpu_info_without_cpuinfo_falls_back_and_leaves_flags_unknown(tmp_path, monkeypatch):
    monkeypatch.setattr("giant_common.provenance.platform.processor", lambda: "x86_64")
    assert cpu_info(tmp_path / "missing") == ("x86_64", None)
    monkeypatch.setattr("giant_common.provenance.platform.processor", lambda: "")
    assert cpu_info(tmp_path / "missing") == (None, None)


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t",
                           *args], check=True, capture_output=True, text=True).stdout.strip()


@needs_git
def test_git_commit_short_hash_and_dirty_only_for_tracked_changes(tmp_path, monkeypatch):
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / "a.txt").write_text("one\n")
    _git(repo, "add", "a.txt")
    _git(repo, "commit", "-q", "-m", "first")
    head = _git(repo, "rev-parse", "--short", "HEAD")
    assert re.fullmatch(r"[0-9a-f]{4,40}", head)
    assert git_commit(repo) == head
    (repo / "untracked.json").write_text("{}\n")          # scratch output: still clean
    assert git_commit(repo) == head
    (repo / "a.txt").write_text("two\n")                   # tracked edit, unstaged
    assert git_commit(repo) == head + "-dirty"
    _git(repo, "add", "a.txt")                             # staged
    assert git_commit(repo) == head + "-dirty"
    _git(repo, "commit", "-q", "-m", "second")
    second = _git(repo, "rev-parse", "--short", "HEAD")
    assert second != head and git_commit(repo) == second
    sub = repo / "sub"                                     # any directory inside the checkout
    sub.mkdir()
    assert git_commit(sub) == second


@needs_git
def test_git_commit_outside_a_checkout_is_none(tmp_path, monkeypatch):
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))
    plain = tmp_path / "plain"
    plain.mkdir()
    assert git_commit(plain) is None


def test_git_commit_without_git_is_none(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))            # no git on PATH
    assert git_commit(tmp_path) is None


def test_stamp_fields():
    before = datetime.datetime.now(datetime.UTC).replace(microsecond=0)
    s = stamp(command=["/opt/venv/bin/giant_bench", "sim", "--json", "out file.json"])
    after = datetime.datetime.now(datetime.UTC)
    assert json.loads(json.dumps(s)) == s
    assert set(s) == {"cpu_model", "cpu_flags", "logical_cores", "load_average", "date",
                      "git_commit", "versions", "command"}
    date = datetime.datetime.fromisoformat(s["date"])
    assert date.utcoffset() == datetime.timedelta(0)
    assert before <= date <= after
    assert s["logical_cores"] == os.cpu_count()
    assert s["load_average"] is None or len(s["load_average"]) == 3
    assert s["versions"]["numpy"] == np.__version__
    assert s["versions"]["python"] == "{}.{}.{}".format(*sys.version_info[:3])
    assert s["command"] == "giant_bench sim --json 'out file.json'"


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(cwd), *sys.path]))
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=60, check=True)


def test_stamp_imports_neither_torch_nor_onnxruntime(tmp_path):
    code = ("import sys; from giant_common.provenance import stamp; stamp(); "
            "print(sorted({'torch', 'onnxruntime'} & set(sys.modules)))")
    assert _run(["-c", code], tmp_path).stdout.strip() == "[]"


def test_command_line_of_python_dash_m(tmp_path):
    (tmp_path / "stamp_probe.py").write_text(
        "from giant_common.provenance import command_line\nprint(command_line())\n")
    out = _run(["-m", "stamp_probe", "--n", "3", "a b"], tmp_path).stdout.strip()
    assert out == "python -m stamp_probe --n 3 'a b'"
    out = _run([str(tmp_path / "stamp_probe.py"), "x"], tmp_path).stdout.strip()
    assert out == "stamp_probe.py x"


def test_distinct_keeps_first_appearances_and_unstamped():
    a, b = {"date": "2026-01-01T00:00:00+00:00"}, {"date": "2026-01-02T00:00:00+00:00"}
    assert distinct([b, a, dict(b), None, a, None]) == [b, a, None]
    assert distinct([]) == []

"""Where and when a figure was measured: one stamp for every JSON written under ``results/``.

A timing or a rate means little without the machine, the code and the command that produced
it: the same episode differs in its last float bit between AVX2 and AVX-512 CPUs, a benchmark
halves when another process shares the cores, and a figure from an uncommitted tree cannot be
reproduced. :func:`stamp` records all of that in one flat dict, so that every writer stamps
the same way and the README can point at the file behind each number.

Nothing here imports torch or onnxruntime: their versions come from the installed
distributions' metadata, which costs nothing and works where importing them would be slow.
"""

from __future__ import annotations

import datetime
import os
import platform
import shlex
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

CPUINFO = Path("/proc/cpuinfo")
FLAGS_OF_INTEREST = ("avx2", "avx512f", "amx_bf16")
"""CPU features that change numerics or speed of numpy/torch/onnxruntime kernels."""
PACKAGES = ("numpy", "onnxruntime", "torch")
GIT_TIMEOUT_S = 10.0


def cpu_info(path: Path = CPUINFO) -> tuple[str | None, dict[str, bool] | None]:
    """The first processor's model name and the flags of interest (present or not).

    Outside Linux (no ``/proc/cpuinfo``) the model falls back to ``platform.processor()``
    and the flags are unknown (None), never guessed as absent.
    """
    model: str | None = None
    flags: set[str] | None = None
    try:
        text = path.read_text()
    except OSError:
        text = ""
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        if not sep:
            continue
        key = key.strip()
        if key == "model name" and model is None:
            model = value.strip() or None
        elif key == "flags" and flags is None:
            flags = set(value.split())
        if model is not None and flags is not None:
            break
    if model is None:
        model = platform.processor() or None
    return model, None if flags is None else {f: f in flags for f in FLAGS_OF_INTEREST}


def _git(repo: Path, *args: str) -> str | None:
    try:
        r = subprocess.run(["git", "--no-optional-locks", "-C", str(repo), *args],
                           capture_output=True, text=True, timeout=GIT_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def git_commit(repo: str | Path | None = None) -> str | None:
    """Short hash of HEAD, with ``-dirty`` if tracked files differ from it; None outside a
    git checkout (or without git).

    ``repo`` defaults to the checkout holding this source file: the figures describe the code
    that ran, whatever the current directory. Untracked files (scratch results, logs) do not
    make the tree dirty; an edit to a tracked file, staged or not, does.
    """
    where = Path(repo) if repo is not None else Path(__file__).resolve().parent
    head = _git(where, "rev-parse", "--short", "HEAD")
    if not head:
        return None
    changes = _git(where, "status", "--porcelain", "--untracked-files=no")
    return head + ("-dirty" if changes else "")


def versions() -> dict[str, str | None]:
    """Python and the numeric packages' versions (None where not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def command_line(command: list[str] | None = None) -> str:
    """The command as a user would retype it: ``python -m module ...`` or ``program ...``.

    ``command`` (program name first) overrides ``sys.argv`` for writers called as functions
    with their own argument list. Absolute paths of the interpreter or of console scripts
    are reduced to their names, so the stamp does not depend on where the venv lives.
    """
    if command is not None:
        args = list(command)
    else:
        args = list(sys.argv)
        # ``python [options] -m module args`` (or ``-c code``): sys.argv is [module file,
        # args], orig_argv the interpreter's whole line, whose part before the args ends
        # with ``-m module``.
        orig = list(getattr(sys, "orig_argv", []))
        prefix = orig[:len(orig) - len(args) + 1]
        if len(prefix) >= 3 and prefix[-2] in ("-m", "-c"):
            args = ["python", *prefix[-2:], *args[1:]]
    if args:
        args[0] = Path(args[0]).name
    return shlex.join(args)


def stamp(command: list[str] | None = None, repo: str | Path | None = None) -> dict:
    """Machine, date, code and command of a measurement, as one JSON-ready dict."""
    model, flags = cpu_info()
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {
        "cpu_model": model,
        "cpu_flags": flags,
        "logical_cores": os.cpu_count(),
        "load_average": load,          # 1, 5, 15 min: others sharing the cores skew timings
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "git_commit": git_commit(repo),
        "versions": versions(),
        "command": command_line(command),
    }


def distinct(stamps) -> list[dict | None]:
    """The different stamps among ``stamps`` (e.g. those of a table cell's episodes, run in
    several sessions), in order of first appearance; None stands for an unstamped item."""
    out: list[dict | None] = []
    for s in stamps:
        if s not in out:
            out.append(s)
    return out

"""Child processes of the bringup: start, watch, stop (no ROS imports).

Every child runs in its own session and process group (``start_new_session``), so that

* the runner decides the order and the escalation of a stop -- SIGINT (rclpy shuts down
  cleanly; local_nav_node sends its robots a zero Twist), then SIGTERM, then SIGKILL -- and
  a Ctrl-C in the terminal reaches only the runner, which then stops every child itself;
* whatever a child may have started (its process group) is stopped with it, and
  :func:`group_members` can prove from /proc that nothing of a stopped child is left.

Where util-linux ``setpriv`` exists, children are started through it with
``--pdeathsig TERM`` so that they also go when the runner itself is killed by SIGKILL (the
one case its handlers cannot cover). All process management happens in the runner's main
thread (the death signal is tied to the thread that started the child).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

POLL_S = 0.02
"""How often a stop checks whether the children have gone."""


def find_executable(package: str, name: str) -> str:
    """Absolute path of a workspace executable: next to this Python (the venv), on PATH, or
    in a colcon install (``<prefix>/lib/<package>/<name>`` of AMENT_PREFIX_PATH, which
    ``source install/setup.bash`` sets and where ``ros2 run`` looks)."""
    candidates = [Path(sys.executable).parent / name]
    found = shutil.which(name)
    if found:
        candidates.append(Path(found))
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        candidates.append(Path(prefix) / "lib" / package / name)
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    raise FileNotFoundError(f"{name} ({package}) not found next to {sys.executable}, on PATH or "
                            "in AMENT_PREFIX_PATH: run `make setup` (or source install/setup.bash)")


def group_members(pgid: int) -> list[int]:
    """Pids of the live (non-zombie) processes in process group ``pgid``, from /proc."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        # /proc/<pid>/stat: pid (comm) state ppid pgrp ...; comm may hold spaces and ')'.
        fields = stat[stat.rfind(")") + 2:].split()
        if len(fields) >= 3 and int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            out.append(int(entry))
    return out


def describe_status(code: int | None) -> str:
    """'exit status 2', 'killed by SIGKILL', or 'running'."""
    if code is None:
        return "running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


_SETPRIV = shutil.which("setpriv")


@dataclass
class Child:
    """One started process: what it is, where it logs, how it ended."""

    name: str
    command: list[str]
    env: dict[str, str]
    log_path: Path
    spec: Any = None                   # what it is (bringup.layout.ChildSpec)
    proc: subprocess.Popen | None = None
    started_wall: float = 0.0          # time.monotonic() of the (last) start
    exited_wall: float | None = None
    returncode: int | None = None
    stopped_by: str = ""               # '' (exited by itself), SIGINT, SIGTERM or SIGKILL
    restarts: int = 0
    history: list[dict] = field(default_factory=list)

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc else None

    def start(self) -> None:
        """Start (or restart) the process, appending to its log."""
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        cmd = list(self.command)
        if _SETPRIV:
            cmd = [_SETPRIV, "--pdeathsig", "TERM", "--", *cmd]
        with open(self.log_path, "ab" if self.restarts else "wb") as log:  # a restart appends
            self.proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, start_new_session=True)
        self.started_wall, self.exited_wall, self.returncode, self.stopped_by = (
            time.monotonic(), None, None, "")

    def poll(self) -> int | None:
        """The exit status once the process has ended (recorded once), else None."""
        if self.proc is None:
            return self.returncode
        code = self.proc.poll()
        if code is not None and self.exited_wall is None:
            self.exited_wall, self.returncode = time.monotonic(), code
        return code

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.poll() is None

    def signal_group(self, sig: signal.Signals) -> None:
        """Send ``sig`` to the child's whole process group (its pgid is its pid)."""
        if self.proc is None:
            return
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, sig)

    def leftovers(self) -> list[int]:
        """Live processes still in this child's process group."""
        return group_members(self.proc.pid) if self.proc is not None else []


def stop_children(children: list[Child], sigint_s: float, sigterm_s: float) -> None:
    """Stop every child and its process group: SIGINT, after ``sigint_s`` SIGTERM, after
    ``sigterm_s`` more SIGKILL; all in parallel, so the total stays under
    ``sigint_s + sigterm_s`` plus the kill. Records in each child how it was stopped."""
    live = [c for c in children if c.proc is not None and (c.alive or c.leftovers())]
    for sig, wait_s in ((signal.SIGINT, sigint_s), (signal.SIGTERM, sigterm_s),
                        (signal.SIGKILL, 2.0)):
        if not live:
            return
        for c in live:
            if c.alive:
                c.stopped_by = sig.name     # the last signal it received while alive
            c.signal_group(sig)
        deadline = time.monotonic() + wait_s
        while live and time.monotonic() < deadline:
            time.sleep(POLL_S)
            live = [c for c in live if c.alive or c.leftovers()]
    for c in children:
        c.poll()

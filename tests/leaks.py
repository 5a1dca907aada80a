"""Processes a test session started and left running (used by tests/conftest.py).

Every process started under pytest inherits ``GIANT_TEST_SESSION`` (the pytest pid, set in
tests/conftest.py), including grandchildren and orphans, so the marker finds them wherever
they were reparented; processes of other runs or of the user never carry this pid.
"""

from __future__ import annotations

import os
from pathlib import Path

LEAK_GRACE_S = 30.0       # a process still exiting (SIGINT handled, DDS teardown) gets this long
# Session-long processes a session fixture owns and stops at the end (the ros2 daemon).
SESSION_PROCESSES = ("ros2-daemon",)


def session_processes(session: int | None = None) -> dict[int, str]:
    """pid -> command line of every other live process started under pytest session
    ``session`` (default: this process's own)."""
    marker = f"GIANT_TEST_SESSION={session or os.getpid()}".encode()
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if marker not in (entry / "environ").read_bytes().split(b"\0"):
                continue
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:                 # gone meanwhile, or not ours to read
            continue
        if cmd and not any(s in cmd for s in SESSION_PROCESSES):   # zombies have no cmdline
            found[int(entry.name)] = cmd.strip()
    return found

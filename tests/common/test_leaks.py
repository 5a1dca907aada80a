"""The leak check of tests/conftest.py finds exactly the processes a session started."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from leaks import session_processes

FAKE_SESSION = 2_000_000_123          # no real pid: no other process carries this marker


def start(*args: str, session: int) -> subprocess.Popen:
    env = {**os.environ, "GIANT_TEST_SESSION": str(session)}
    return subprocess.Popen(list(args), env=env, start_new_session=True)


def test_finds_the_session_s_orphans_and_nothing_else():
    # a grandchild orphaned by its parent's exit carries the marker to its new parent (init)
    orphaner = start(sys.executable, "-c",
                     "import subprocess; print(subprocess.Popen(['sleep', '61']).pid)",
                     session=FAKE_SESSION)
    orphaner.wait(timeout=30)
    other = start("sleep", "62", session=FAKE_SESSION + 1)
    daemon = start(sys.executable, "-c", "import time; time.sleep(63)", "ros2-daemon",
                   session=FAKE_SESSION)
    try:
        deadline = time.monotonic() + 10
        while not (found := session_processes(FAKE_SESSION)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert list(found.values()) == ["sleep 61"], found      # not the other run's, not
        (pid,) = found                                           # the session-long daemon
        os.kill(pid, 9)
        deadline = time.monotonic() + 10
        while session_processes(FAKE_SESSION) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert session_processes(FAKE_SESSION) == {}             # killed: gone (or a zombie)
    finally:
        for p in (other, daemon):
            p.kill()
            p.wait(timeout=10)

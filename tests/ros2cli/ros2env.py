"""Process helpers of the ros2 CLI tests: an environment, commands in it, process groups."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def group_alive(pgid: int) -> bool:
    """True while any process of the process group ``pgid`` exists (zombies included)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


class Ros2:
    """The ros2 tools' environment and ways to run commands in it."""

    def __init__(self, env: dict[str, str], tmp: Path) -> None:
        self.env = env
        self.tmp = tmp

    def run(self, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
        """``args`` (e.g. ``"ros2", "topic", "list"``) to completion, output captured."""
        return subprocess.run(list(args), env=self.env, cwd=REPO, capture_output=True,
                              text=True, timeout=timeout)

    @contextlib.contextmanager
    def start(self, *args: str, log: Path) -> Iterator[subprocess.Popen]:
        """``args`` in a session of its own for the block; afterwards SIGINT to the whole
        process group (as Ctrl-C in a terminal), then SIGKILL if anything is left."""
        with log.open("w") as out:
            proc = subprocess.Popen(list(args), env=self.env, cwd=REPO, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
            try:
                yield proc
            finally:
                stop_group(proc)


def stop_group(proc: subprocess.Popen, sigint_wait_s: float = 30) -> None:
    """SIGINT to ``proc``'s process group, then SIGKILL after ``sigint_wait_s``."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGINT)
    deadline = time.monotonic() + sigint_wait_s
    while group_alive(proc.pid) and time.monotonic() < deadline:
        proc.poll()
        time.sleep(0.1)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)


def wait_for(condition: Callable[[], bool], timeout: float, proc: subprocess.Popen | None = None,
             period: float = 0.2) -> bool:
    """Poll ``condition`` until true or ``timeout`` s pass (early False if ``proc`` ended)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        if proc is not None and proc.poll() is not None:
            return condition()
        time.sleep(period)
    return condition()

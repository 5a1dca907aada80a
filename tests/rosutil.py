"""Helpers for ROS round-trip tests between real processes.

``node_process`` starts one of the workspace's executables (from the venv PATH) as a child
process with the test's DDS environment and guarantees it is gone afterwards; ``TestNode``
is an rclpy node living in the pytest process with a helper to spin until a condition holds.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"


def executable(name: str) -> str:
    """Absolute path of a console script installed in the venv (next to this python)."""
    exe = Path(sys.executable).parent / name
    if exe.exists():
        return str(exe)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"{name} not on PATH: run `make setup`")
    return found


@contextlib.contextmanager
def node_process(name: str, *args: str, env: dict[str, str] | None = None,
                 log: Path | None = None) -> Iterator[subprocess.Popen]:
    """Run ``name args...`` for the duration of the block; SIGINT then SIGKILL on exit."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    out = open(log, "w") if log else subprocess.DEVNULL  # noqa: SIM115
    proc = subprocess.Popen([executable(name), *args], env=full_env, stdout=out,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)
        if log:
            out.close()


def spin_until(node, condition: Callable[[], bool], timeout: float = 20.0,
               proc: subprocess.Popen | None = None) -> bool:
    """Spin ``node`` until ``condition()`` is true or ``timeout`` seconds pass.

    Returns the final value of the condition; stops early if ``proc`` has exited.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        if proc is not None and proc.poll() is not None:
            break
        spin_once(node, 0.05)
    return condition()


_EXECUTORS: dict[int, object] = {}


def spin_once(node, timeout_sec: float = 0.05) -> None:
    """``rclpy.spin_once`` that also works for nodes created in a non-default context."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ex = _EXECUTORS.get(id(node))
    if ex is None or getattr(ex, "_giant_node", None) is not node:
        ex = SingleThreadedExecutor(context=node.context)
        ex.add_node(node)
        ex._giant_node = node
        _EXECUTORS[id(node)] = ex
    rclpy.spin_once(node, executor=ex, timeout_sec=timeout_sec)

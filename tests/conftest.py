"""Workspace-wide pytest setup.

DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and every test session gets
its own ROS_DOMAIN_ID so that concurrent runs on one host never see each other's topics: a
domain *claimed* with a lock file (giant_common.domain), not derived from the pid, which
collided. Both are set before anything imports rclpy.

Every process a test starts inherits ``GIANT_TEST_SESSION`` (this pytest's pid). After each
module, any such process still alive -- a node a test failed to stop, orphaned when its
parent went -- is a leak: it keeps a DDS participant in the domain, and with Fast DDS's
loopback discovery (32 participant slots per host and domain) enough of them leave later
processes unable to discover each other. The module's teardown kills it and fails, naming it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("GIANT_CONFIG_DIR", str(Path(__file__).resolve().parents[1] / "config"))
os.environ["GIANT_TEST_SESSION"] = str(os.getpid())

from giant_common.domain import ensure_domain_env  # noqa: E402 - after the environment is set

ensure_domain_env()

sys.path.insert(0, str(Path(__file__).resolve().parent))

from leaks import LEAK_GRACE_S, session_processes  # noqa: E402 - needs the path above


@pytest.fixture(autouse=True, scope="module")
def no_process_left_behind():
    yield
    deadline = time.monotonic() + LEAK_GRACE_S
    while (left := session_processes()) and time.monotonic() < deadline:
        time.sleep(0.5)
    for pid in left:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    if left:
        pytest.fail("processes left running after the module (killed now):\n"
                    + "\n".join(f"  pid {pid}: {cmd[:300]}" for pid, cmd in left.items()),
                    pytrace=False)

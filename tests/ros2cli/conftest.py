"""System tests with the real ``ros2`` command line and ``ros2 launch`` (``../shared/ros2-tools``).

The PyPI wheels have neither; the Jazzy sources of both sit beside the project for developers
and CI (``../shared/ros2-tools``, see its README), not in a fresh clone: every test here skips,
saying so, when they are absent. Once per session the tools are installed with their
``install.sh`` into a temporary directory and the workspace is built there with ``colcon
build --symlink-install`` (so ``ros2 run`` and ``ros2 launch giant_bringup ...`` run the
current sources, never a stale ``install/``); the environment is what ``install/setup.bash``
and the tools' ``env.sh`` give, with loopback-only discovery (tests/conftest.py) and a
ROS_DOMAIN_ID claimed for these tests alone: the ros2 daemon that the first ``ros2`` command
starts lives for the rest of the session (it is stopped at the end), and in a domain of its
own it never sees, nor takes discovery slots from, the other modules' processes.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from giant_common.domain import claim_domain, release_domain
from ros2env import REPO, Ros2

CANDIDATES = (REPO.parent / "shared" / "ros2-tools", Path("/work/shared/ros2-tools"))
SETUP_TIMEOUT_S = 600      # pip from the package index + colcon build, on a loaded machine


def tools_dir() -> Path | None:
    return next((p for p in CANDIDATES if (p / "install.sh").is_file()), None)


def _run_setup(cmd: list[str], env: dict[str, str], log: Path, what: str) -> None:
    with log.open("w") as out:
        r = subprocess.run(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, cwd=REPO,
                           timeout=SETUP_TIMEOUT_S)
    if r.returncode != 0:
        pytest.fail(f"{what} failed (exit {r.returncode}):\n{log.read_text()[-4000:]}")


@pytest.fixture(scope="session")
def ros2(tmp_path_factory) -> Iterator[Ros2]:
    tools = tools_dir()
    if tools is None:
        pytest.skip("the real ros2 tools are not here (looked for "
                    f"{' and '.join(str(c) for c in CANDIDATES)}): the PyPI wheels have no "
                    "ros2 CLI and no ros2 launch")
    tmp = tmp_path_factory.mktemp("ros2cli")
    base = dict(os.environ)
    bindir = str(Path(sys.executable).parent)
    base["PATH"] = bindir + os.pathsep + base.get("PATH", "")
    base["PYTHON"] = sys.executable
    for key in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH"):
        base.pop(key, None)      # only this session's workspace, never a stale install/
    _run_setup(["bash", str(tools / "install.sh"), str(tmp / "tools")], base,
               tmp / "install_tools.log", "ros2-tools install.sh")
    ws = tmp / "ws"
    _run_setup([str(Path(bindir) / "colcon"), "--log-base", str(ws / "log"), "build",
                "--symlink-install", "--base-paths", str(REPO / "src"),
                "--build-base", str(ws / "build"), "--install-base", str(ws / "install")],
               base, tmp / "colcon.log", "colcon build of the workspace")
    script = (f'source "{ws}/install/setup.bash" && source "{tools}/env.sh" "{tmp / "tools"}"'
              " && env -0")
    out = subprocess.run(["bash", "-c", script], env=base, capture_output=True, check=True,
                         cwd=REPO, timeout=60).stdout.decode()
    env = dict(item.split("=", 1) for item in out.split("\0") if "=" in item)
    domain = claim_domain(exclude={int(os.environ["ROS_DOMAIN_ID"])})
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_LOG_DIR"] = str(tmp / "ros_log")
    env["PYTHONUNBUFFERED"] = "1"
    r2 = Ros2(env, tmp)
    try:
        yield r2
    finally:
        r2.run("ros2", "daemon", "stop", timeout=60)
        release_domain(domain)

"""After ``make setup``, ``source install/setup.bash`` lets the ament index find the wheels.

The PyPI wheels (std_srvs, nav_msgs, ...) keep their ament index in the venv; giant_common's
colcon hook, written by ``make build``, appends the venv to AMENT_PREFIX_PATH. Checked on the
project's own ``install/`` (as a user sources it) with nothing else on AMENT_PREFIX_PATH: the
ros2 tools' own environment script would add the venv itself.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from ros2env import REPO

SETUP = REPO / "install" / "setup.bash"


def sourced(ros2, command: str) -> subprocess.CompletedProcess:
    """``command`` in bash after sourcing only install/setup.bash (plus the tools' PATH and
    PYTHONPATH, which carry no ament prefix of the venv)."""
    env = {k: v for k, v in ros2.env.items()
           if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH")}
    tools = [p for p in ros2.env["PYTHONPATH"].split(os.pathsep)
             if p.startswith(str(ros2.tmp / "tools"))]
    script = (f'source "{SETUP}" && export PYTHONPATH="{os.pathsep.join(tools)}:$PYTHONPATH"'
              f" && {command}")
    return subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True,
                          timeout=60, cwd=REPO)


@pytest.fixture
def installed():
    if not SETUP.is_file():
        pytest.skip(f"{SETUP} is absent: run `make setup` first")


def test_setup_bash_puts_the_venv_on_the_ament_prefix_path(ros2, installed):
    r = sourced(ros2, 'echo "$AMENT_PREFIX_PATH"')
    assert sys.prefix in r.stdout.strip().split(os.pathsep), (
        f"{r.stdout}{r.stderr}: run `make build` (it writes the venv's colcon hook)")


def test_ros2_pkg_and_interface_find_the_wheels(ros2, installed):
    r = sourced(ros2, "ros2 pkg prefix std_srvs")
    assert r.returncode == 0 and r.stdout.strip() == sys.prefix, r.stdout + r.stderr
    r = sourced(ros2, "ros2 interface show std_srvs/srv/Trigger")
    assert r.returncode == 0, r.stderr
    assert [ln.split()[:2] for ln in r.stdout.splitlines() if ln.strip()] == [
        ["---"], ["bool", "success"], ["string", "message"]]
    r = sourced(ros2, "ros2 pkg prefix giant_sim")
    assert r.stdout.strip() == str(REPO / "install" / "giant_sim"), r.stdout + r.stderr

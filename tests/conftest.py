"""Workspace-wide pytest setup.

DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and every test session gets
its own ROS_DOMAIN_ID so that concurrent runs on one host never see each other's topics: a
domain *claimed* with a lock file (giant_common.domain), not derived from the pid, which
collided. Both are set before anything imports rclpy.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("GIANT_CONFIG_DIR", str(Path(__file__).resolve().parents[1] / "config"))

from giant_common.domain import ensure_domain_env  # noqa: E402 - after the environment is set

ensure_domain_env()

sys.path.insert(0, str(Path(__file__).resolve().parent))

"""Workspace-wide pytest setup.

DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and every test session gets
its own ROS_DOMAIN_ID so that concurrent runs on one host never see each other's topics.
Both are set before anything imports rclpy.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ.setdefault("GIANT_CONFIG_DIR", str(Path(__file__).resolve().parents[1] / "config"))

sys.path.insert(0, str(Path(__file__).resolve().parent))

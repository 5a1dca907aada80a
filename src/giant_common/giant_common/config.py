"""Locating and reading the workspace's YAML configuration (the one source of every constant).

The same files are ROS 2 parameter files (``<node>: ros__parameters: {...}``) and the cores'
defaults, so a value is changed in exactly one place. They are found, in order, in
``$GIANT_CONFIG_DIR``, next to the source tree (editable install, the package's ``config``
symlink) and in the colcon install's ``share/giant_common/config`` (installed once, by
giant_common).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import yaml

PACKAGE = "giant_common"


class ConfigError(ValueError):
    """A configuration file is missing or malformed; the message names the file and key."""


def config_dir() -> Path:
    """Directory holding the workspace's YAML configuration."""
    env = os.environ.get("GIANT_CONFIG_DIR")
    here = Path(__file__).resolve()
    candidates = [Path(env)] if env else []
    candidates += [here.parents[1] / "config"]
    candidates += [p / "share" / PACKAGE / "config" for p in here.parents]
    candidates.append(Path(sys.prefix) / "share" / PACKAGE / "config")
    for c in candidates:
        if (c / "robot.yaml").is_file():
            return c
    raise ConfigError(f"no GIANT config directory found (looked in {[str(c) for c in candidates]});"
                      " set GIANT_CONFIG_DIR")


def load_yaml(path: str | os.PathLike) -> Any:
    """Read a YAML file, turning every failure into a ConfigError naming the file."""
    p = Path(path)
    try:
        with p.open() as f:
            return yaml.safe_load(f)
    except FileNotFoundError as e:
        raise ConfigError(f"{p}: file not found") from e
    except yaml.YAMLError as e:
        raise ConfigError(f"{p}: malformed YAML: {e}") from e


def ros_parameters(path: str | os.PathLike, node: str = "/**") -> dict[str, Any]:
    """The ``ros__parameters`` block of ``node`` in a ROS 2 parameter file."""
    doc = load_yaml(path)
    try:
        block = doc[node]["ros__parameters"]
    except (TypeError, KeyError) as e:
        raise ConfigError(f"{path}: expected '{node}: ros__parameters:' at the top level") from e
    if not isinstance(block, dict):
        raise ConfigError(f"{path}: '{node}.ros__parameters' must be a mapping")
    return block


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> ROS-style dotted names (``robot.radius``)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out



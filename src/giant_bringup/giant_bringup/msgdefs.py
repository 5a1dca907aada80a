"""ROS 2 message types by name, and their complete ``ros2msg`` definitions for MCAP schemas.

A recorder that subscribes to topics it only knows by name needs two things per type: the
Python class (to create a generic subscription) and the full message definition (the MCAP
schema, so that Foxglove, ``ros2 bag`` and the mcap readers can decode the CDR bytes without
having the type installed). The definition is built the way rosbag2 builds it
(rosbag2_cpp's local message definition source, documented in rosbag2's
``docs/message_definition_encoding.md``): the top-level ``.msg`` file verbatim, then every
type it uses, recursively and each once, as a two-line delimiter (80 ``=`` and
``MSG: pkg/Name``) followed by that ``.msg`` file. The ``.msg`` files come from the share
directories of the installed message packages: the PyPI ``ros-jazzy-*`` wheels put them in
``<venv>/share/<pkg>/msg/``, a full ROS install in every ``AMENT_PREFIX_PATH`` entry.

No rclpy here: only the generated message modules and rosidl_adapter's .msg parser.
"""

from __future__ import annotations

import importlib
import os
import sys
from functools import cache
from pathlib import Path

from rosidl_adapter.parser import parse_message_string

DELIMITER = "=" * 80
# Nesting bound of the recursive walk over dependencies: a deeper chain means a cycle.
MAX_DEPTH = 50


class MessageTypeError(LookupError):
    """A type name that is malformed, not installed, or has no .msg definition."""


def split_type(type_name: str) -> tuple[str, str, str]:
    """``"sensor_msgs/msg/LaserScan"`` or ``"sensor_msgs/LaserScan"`` -> (pkg, "msg", name)."""
    parts = type_name.strip("/").split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(p.replace("_", "a").isalnum() for p in parts):
        raise MessageTypeError(f"type {type_name!r}: expected 'package/msg/Type' "
                               "(e.g. sensor_msgs/msg/LaserScan)")
    return parts[0], parts[1], parts[2]


def import_type(type_name: str):
    """The generated Python class of a message type (``sensor_msgs/msg/LaserScan``)."""
    pkg, kind, name = split_type(type_name)
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
        return getattr(module, name)
    except (ImportError, AttributeError) as e:
        raise MessageTypeError(f"type {type_name!r} is not installed in this Python "
                               f"({type(e).__name__}: {e})") from e


def share_roots() -> list[Path]:
    """Where message packages' share directories live: AMENT_PREFIX_PATH, then the venv."""
    roots = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
             if p]
    roots.append(Path(sys.prefix) / "share")
    return roots


@cache
def msg_file_text(pkg: str, name: str) -> str:
    """The text of ``<share>/<pkg>/msg/<name>.msg`` from the first root that has it."""
    for root in share_roots():
        f = root / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f.read_text()
    raise MessageTypeError(f"no definition {pkg}/msg/{name}.msg under "
                           f"{[str(r) for r in share_roots()]}")


def dependencies(pkg: str, name: str) -> list[str]:
    """Non-primitive field types of ``pkg/name`` as sorted ``pkg/Type`` names (no nesting)."""
    spec = parse_message_string(pkg, name, msg_file_text(pkg, name))
    deps = {f"{f.type.pkg_name or pkg}/{f.type.type}" for f in spec.fields
            if not f.type.is_primitive_type()}
    return sorted(deps)


@cache
def full_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of a type: the MCAP schema data rosbag2 writes."""
    pkg, kind, name = split_type(type_name)
    if kind != "msg":
        raise MessageTypeError(f"type {type_name!r}: only messages (pkg/msg/Type) can be "
                               "recorded")
    seen: set[str] = set()

    def text_of(p: str, n: str, depth: int) -> str:
        if depth > MAX_DEPTH:
            raise MessageTypeError(f"{type_name}: message definitions nest deeper than "
                                   f"{MAX_DEPTH} (cycle?)")
        out = msg_file_text(p, n)
        for dep in dependencies(p, n):
            if dep not in seen:
                seen.add(dep)
                dp, dn = dep.split("/")
                out += f"\n{DELIMITER}\nMSG: {dep}\n" + text_of(dp, dn, depth + 1)
        return out

    return text_of(pkg, name, 0)

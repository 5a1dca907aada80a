"""ROS 2 messages as YAML, the way ``ros2 topic echo`` prints them.

The PyPI wheels ship neither the ros2 CLI nor ``rosidl_runtime_py`` (whose
``message_to_yaml`` the CLI uses), so this is the small equivalent: fields in definition
order (``get_fields_and_field_types``), nested messages as mappings, arrays and sequences
as lists cut after ``truncate_length`` items with a final ``'...'`` (ros2's default: 128),
optionally replaced by a ``<sequence type: ..., length: N>`` note (``no_arr``). No rclpy.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np
import yaml

ELLIPSIS = "..."


def is_message(value: Any) -> bool:
    return hasattr(type(value), "get_fields_and_field_types")


def to_plain(value: Any, truncate_length: int | None = None, no_arr: bool = False,
             no_str: bool = False, type_name: str = "") -> Any:
    """A message (or field value) as plain dicts, lists and scalars, ready for YAML."""
    if is_message(value):
        return {name: to_plain(getattr(value, name), truncate_length, no_arr, no_str, ftype)
                for name, ftype in value.get_fields_and_field_types().items()}
    if isinstance(value, array.array | np.ndarray | list | tuple):
        if no_arr:
            return f"<{type_name or 'sequence'}, length: {len(value)}>"
        items = list(value) if truncate_length is None else list(value[:truncate_length])
        out = [to_plain(v, truncate_length, no_arr, no_str) for v in items]
        if truncate_length is not None and len(value) > truncate_length:
            out.append(ELLIPSIS)
        return out
    if isinstance(value, bytes):        # a `byte` field: one byte, printed as ros2 does
        return repr(value)
    if isinstance(value, str):
        if no_str:
            return f"<string, length: {len(value)}>"
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + ELLIPSIS
        return value
    if isinstance(value, np.generic):
        return value.item()
    return value


def field_of(msg: Any, path: str) -> Any:
    """``msg.pose.pose.position`` for path ``pose.pose.position``; ValueError names the options."""
    value = msg
    for part in [p for p in path.split(".") if p]:
        if not is_message(value) or part not in value.get_fields_and_field_types():
            options = sorted(value.get_fields_and_field_types()) if is_message(value) else []
            raise ValueError(f"--field {path!r}: no field {part!r} here"
                             + (f" (fields: {options})" if options else " (not a message)"))
        value = getattr(value, part)
    return value


def to_yaml(value: Any, truncate_length: int | None = None, no_arr: bool = False,
            no_str: bool = False, flow_style: bool = False) -> str:
    """YAML text of a message or field value (no trailing document marker)."""
    plain = to_plain(value, truncate_length, no_arr, no_str)
    text = yaml.safe_dump(plain, default_flow_style=flow_style, sort_keys=False,
                          allow_unicode=True, width=10_000)
    end = "\n...\n"                       # PyYAML's document end after a bare scalar
    return (text[:-len(end)] if text.endswith(end) else text).rstrip("\n")

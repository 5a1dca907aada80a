"""The workspace's YAML configuration: where it lives, and the one typed loader for it.

The same files are ROS 2 parameter files (``<node>: ros__parameters: {...}``) and the cores'
defaults, so a value is changed in exactly one place. They are found, in order, in
``$GIANT_CONFIG_DIR``, next to the source tree (editable install, the package's ``config``
symlink) and in the colcon install's ``share/giant_common/config`` (installed once, by
giant_common).

Every package describes its parameters once, as a frozen dataclass whose fields carry their
ROS name and accepted values (:func:`param`, :func:`choice`, :func:`in_range`), and builds it
with :func:`from_params` from a ``ros__parameters`` block (nested or dotted keys) or from a
node's declared values. Values are coerced by the type hints, strictly: ``'false'`` is not a
bool and ``1.5`` is not an int, because a silently wrong type is how a robot ends up running
with a parameter nobody set. Every failure is a :class:`ConfigError` worded
``<source>: parameter '<name>' must be <accepted values>, got <value>``, which the nodes print
as their one-line exit message (status 2).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import os
import sys
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import MISSING, dataclass
from pathlib import Path
from typing import Any, NoReturn, TypeVar, get_args, get_origin, get_type_hints

import yaml

PACKAGE = "giant_common"
T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration file or parameter is missing or malformed; the message names the
    source, the parameter and the accepted values (the workspace's one configuration error)."""


# ------------------------------------------------------------------------- files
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


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> ROS-style dotted names (``robot.radius``); dotted keys stay as they are."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


# ------------------------------------------------------------------------- accepted values
@dataclass(frozen=True)
class Check:
    """What a parameter accepts: a predicate and its wording for the error message.

    ``numeric`` wordings (``> 0``, ``in [0, 1)``) are read after the type (``a number > 0``).
    """

    accepted: str
    ok: Callable[[Any], bool]
    numeric: bool = False

    def describe(self, type_words: str) -> str:
        return f"{type_words} {self.accepted}" if self.numeric else self.accepted


def choice(*values: Any) -> Check:
    """One of ``values``."""
    return Check(f"one of {list(values)}", lambda v: v in values)


def in_range(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
             hi_open: bool = False) -> Check:
    """``lo <= v <= hi`` (``<`` where open; a missing bound is no bound). NaN is never in range."""
    if lo is not None and hi is not None:
        words = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    elif lo is not None:
        words = f"{'>' if lo_open else '>='} {lo:g}"
    elif hi is not None:
        words = f"{'<' if hi_open else '<='} {hi:g}"
    else:
        words = "any value"

    def ok(v: Any) -> bool:
        v = float(v)
        if math.isnan(v):
            return False
        if lo is not None and not (v > lo if lo_open else v >= lo):
            return False
        return hi is None or (v < hi if hi_open else v <= hi)

    return Check(words, ok, numeric=True)


POSITIVE = in_range(0.0, lo_open=True)
NON_NEGATIVE = in_range(0.0)
FINITE = Check("finite", math.isfinite, numeric=True)
FINITE_POSITIVE = Check("> 0 (finite)", lambda v: math.isfinite(v) and v > 0.0, numeric=True)
FINITE_NON_NEGATIVE = Check(">= 0 (finite)", lambda v: math.isfinite(v) and v >= 0.0,
                            numeric=True)


def non_empty(example: str) -> Check:
    """A non-empty string, such as ``example``."""
    return Check(f"a non-empty string, e.g. {example!r}", lambda v: bool(v))


def param(default: Any = MISSING, *, ros: str | None = None, check: Check | None = None,
          note: str = "") -> Any:
    """A dataclass field with its ROS name (default: the field name, under its section's
    prefix), the values it accepts and a note for the message (unit, what 0 means).

    ``ros=""`` on a nested-dataclass field puts its parameters at the top level instead of
    under ``<field>.``. Mutable defaults (lists) are not allowed: fields are tuples.
    """
    return dataclasses.field(default=default,
                             metadata={"ros": ros, "check": check, "note": note})


def message(name: str, accepted: str, value: Any, source: str | None = None) -> str:
    """The workspace's wording of a bad parameter."""
    head = f"{source}: " if source else ""
    return f"{head}parameter '{name}' must be {accepted}, got {value!r}"


def fail(name: str, accepted: str, value: Any, source: str | None = None) -> NoReturn:
    raise ConfigError(message(name, accepted, value, source))


def need(ok: bool, name: str, accepted: str, value: Any, source: str | None = None) -> None:
    """Raise the standard ConfigError unless ``ok`` (for checks across several fields)."""
    if not ok:
        fail(name, accepted, value, source)


def check_choice(name: str, value: Any, choices: Iterable[Any], source: str | None = None) -> Any:
    """``value`` if it is one of ``choices``, else the standard ConfigError."""
    c = tuple(choices)
    need(value in c, name, f"one of {list(c)}", value, source)
    return value


def check_range(name: str, value: Any, lo: float | None = None, hi: float | None = None, *,
                lo_open: bool = False, hi_open: bool = False,
                source: str | None = None) -> Any:
    """``value`` if it is a number in the range (see :func:`in_range`), else ConfigError."""
    c = in_range(lo, hi, lo_open=lo_open, hi_open=hi_open)
    ok = isinstance(value, int | float) and not isinstance(value, bool) and c.ok(value)
    need(ok, name, c.describe("a number"), value, source)
    return value


# ------------------------------------------------------------------------- coercion
def _type_words(hint: Any) -> str:
    origin, args = get_origin(hint), get_args(hint)
    if hint is bool:
        return "true or false"
    if hint is int:
        return "an integer"
    if hint is float:
        return "a number"
    if hint is str:
        return "a string"
    if origin in (typing.Union, types.UnionType):
        arms = [a for a in args if a is not type(None)]
        return " or ".join(_type_words(a) for a in arms) + (" or null" if len(arms) < len(args)
                                                              else "")
    if origin in (tuple, list):
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} ({', '.join(_type_words(a) for a in args)})"
        return f"a list of ({_type_words(args[0]) if args else 'values'})"
    return getattr(hint, "__name__", str(hint))


class _NotCoercibleError(Exception):
    pass


def _coerce(value: Any, hint: Any) -> Any:
    """``value`` as ``hint`` (bool, int, float, str, unions with None, tuples, lists)."""
    origin, args = get_origin(hint), get_args(hint)
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if isinstance(value, bool):
            raise _NotCoercibleError
        if isinstance(value, numbers.Integral):
            return int(value)
        if isinstance(value, numbers.Real) and math.isfinite(value) and value == int(value):
            return int(value)
    elif hint is float:
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            return float(value)
    elif hint is str:
        if isinstance(value, str):
            return value
    elif hint is Any:
        return value
    elif origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a)
            except _NotCoercibleError:
                pass
    elif origin in (tuple, list) and (not isinstance(value, str | bytes | Mapping)
                                      and hasattr(value, "__iter__")):
        items = list(value)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(items) != len(args):
                raise _NotCoercibleError
            out = [_coerce(v, a) for v, a in zip(items, args, strict=True)]
        else:
            out = [_coerce(v, args[0]) for v in items] if args else items
        return tuple(out) if origin is tuple else out
    raise _NotCoercibleError


def coerce(name: str, value: Any, hint: Any, check: Check | None = None, note: str = "",
           source: str | None = None) -> Any:
    """``value`` coerced to ``hint`` and checked against ``check``; ConfigError otherwise."""
    words = _type_words(hint)
    accepted = check.describe(words) if check else words
    if note:
        accepted += f" ({note})"
    try:
        out = _coerce(value, hint)
    except _NotCoercibleError:
        fail(name, accepted, value, source)
    if check is not None and not (out is None or check.ok(out)):
        fail(name, accepted, value, source)
    return out


# ------------------------------------------------------------------------- dataclasses
def _is_section(hint: Any) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


@functools.cache
def _fields(cls: type) -> list[tuple[dataclasses.Field, Any]]:
    hints = get_type_hints(cls)
    return [(f, hints[f.name]) for f in dataclasses.fields(cls) if f.init]


def _ros_name(f: dataclasses.Field, prefix: str) -> str:
    ros = f.metadata.get("ros")
    return prefix + (f.name if ros is None else ros)


def _prefix_of(f: dataclasses.Field, prefix: str) -> str:
    ros = f.metadata.get("ros")
    name = f.name if ros is None else ros
    return f"{prefix}{name}." if name else prefix


def check_fields(obj: Any) -> None:
    """Coerce and check every field of ``obj`` in place (call from ``__post_init__``), so a
    dataclass built directly or by ``dataclasses.replace`` is checked as the loader checks."""
    for f, hint in _fields(type(obj)):
        if _is_section(hint):
            continue
        v = coerce(_ros_name(f, ""), getattr(obj, f.name), hint, f.metadata.get("check"),
                   f.metadata.get("note", ""))
        object.__setattr__(obj, f.name, v)


class Checked:
    """Mixin for parameter dataclasses: ``__post_init__`` runs :func:`check_fields`.

    Subclasses with checks across fields override ``__post_init__`` and call ``super()``.
    """

    def __post_init__(self) -> None:
        check_fields(self)


def param_names(cls: type, prefix: str = "") -> list[str]:
    """Every ROS parameter name of a parameter dataclass, in field order."""
    out: list[str] = []
    for f, hint in _fields(cls):
        if _is_section(hint):
            out += param_names(hint, _prefix_of(f, prefix))
        else:
            out.append(_ros_name(f, prefix))
    return out


def _build(cls: type, flat: Mapping[str, Any], prefix: str, source: str, used: set[str]) -> Any:
    kwargs: dict[str, Any] = {}
    for f, hint in _fields(cls):
        if _is_section(hint):
            kwargs[f.name] = _build(hint, flat, _prefix_of(f, prefix), source, used)
            continue
        name = _ros_name(f, prefix)
        if name in flat:
            used.add(name)
            kwargs[f.name] = coerce(name, flat[name], hint, f.metadata.get("check"),
                                    f.metadata.get("note", ""), source)
        elif f.default is MISSING and f.default_factory is MISSING:
            raise ConfigError(f"{source}: parameter '{name}' is missing "
                              f"(must be {_type_words(hint)})")
    try:
        return cls(**kwargs)
    except ConfigError as e:
        text = str(e)
        raise ConfigError(text if text.startswith(f"{source}:") else f"{source}: {text}") from None


def from_params(cls: type[T], block: Mapping[str, Any], source: str = "parameters", *,
                unknown: str = "error") -> T:
    """Build the parameter dataclass ``cls`` from a ``ros__parameters`` mapping.

    ``block`` may be nested (as in the YAML) or hold ROS-dotted names (as a node's declared
    values); fields with a default may be absent. ``unknown="error"`` rejects names that no
    field takes (a typo must not be ignored); ``"ignore"`` lets a block shared with other
    readers through.
    """
    if not isinstance(block, Mapping):
        raise ConfigError(f"{source}: parameters must be a mapping, got {block!r}")
    flat = flatten(block)
    used: set[str] = set()
    obj = _build(cls, flat, "", source, used)
    extra = sorted(set(flat) - used)
    if extra and unknown == "error":
        raise ConfigError(f"{source}: unknown parameter(s) {extra}; accepted: "
                          f"{param_names(cls)}")
    return obj


def load(cls: type[T], path: str | os.PathLike, node: str = "/**", *,
         extra: Mapping[str, Any] | None = None, unknown: str = "error") -> T:
    """``cls`` from the ``node`` block of the parameter file ``path`` (plus ``extra`` values,
    by ROS name, e.g. constants taken from robot.yaml)."""
    values = flatten(ros_parameters(path, node))
    values.update(extra or {})
    return from_params(cls, values, str(path), unknown=unknown)


def _ros_value(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def to_params(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Every parameter of a parameter dataclass by ROS name (tuples as lists): what a node
    declares, and what :func:`from_params` reads back."""
    out: dict[str, Any] = {}
    for f, hint in _fields(type(obj)):
        v = getattr(obj, f.name)
        if _is_section(hint):
            out.update(to_params(v, _prefix_of(f, prefix)))
        else:
            out[_ros_name(f, prefix)] = _ros_value(v)
    return out


def with_overrides(obj: T, overrides: Mapping[str, Any], source: str = "parameters") -> T:
    """A copy of ``obj`` with values replaced by ROS name; unknown names are errors."""
    values = to_params(obj)
    values.update(flatten(overrides))
    return from_params(type(obj), values, source)

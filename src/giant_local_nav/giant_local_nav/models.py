"""Where the shipped GIANT models live and how a ``model`` parameter becomes a file.

The trained models are package data: ``giant_local_nav/models/<file>`` in the source tree,
installed to ``share/giant_local_nav/models`` by colcon (setup.py ``data_files``). They are
looked up, in this order, in the ament share directory (a colcon / ROS install; only when
``ament_index_python`` is importable and knows the package) and in the package's own
``models`` directory (pip editable install, the venv). A missing file is an error that
names every place searched -- never a silent fallback to another variant or a random net.
"""

from __future__ import annotations

import os
from pathlib import Path

from giant_local_nav.variants import VARIANTS, variant

PACKAGE = "giant_local_nav"


class ModelError(RuntimeError):
    """A policy model is missing, unreadable or does not match the observation layout."""


def model_dirs() -> list[Path]:
    """Directories searched for shipped models, in order."""
    dirs: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory(PACKAGE)) / "models")
    except (ImportError, LookupError, OSError, ValueError):
        pass  # no ROS install on this path: the package directory below is the only place
    own = Path(__file__).resolve().parent / "models"
    if own not in dirs:
        dirs.append(own)
    return dirs


def shipped_file(name: str, what: str) -> Path:
    """The shipped model file ``name`` (of ``what``, for the message); ModelError naming the
    searched paths if absent."""
    searched = [d / name for d in model_dirs()]
    for candidate in searched:
        if candidate.is_file():
            return candidate
    raise ModelError(f"no shipped model for {what}: {name} not found in "
                     f"{[str(p) for p in searched]}; train one with giant_train or set the "
                     "'model' parameter to an ONNX file")


def resolve_file(model: str | os.PathLike | None, name: str, what: str) -> Path:
    """The ``model`` parameter as a path: itself when given, else the shipped file ``name``."""
    if model is None or str(model) == "":
        return shipped_file(name, what)
    path = Path(model).expanduser()
    if not path.is_file():
        raise ModelError(f"model file not found: {path} (parameter 'model'; leave it empty for "
                         f"the shipped {name})")
    return path


def shipped_model(key: str) -> Path:
    """The shipped model file of variant ``key`` (``variants.TABLE``, produced by
    ``giant_train``, see the models' model cards); ModelError naming the searched paths if
    absent."""
    return shipped_file(variant(key, VARIANTS).model_file, f"variant {key!r}")


def resolve_model(model: str | os.PathLike | None, key: str) -> Path:
    """The ``model`` parameter as a path: itself when given, else variant ``key``'s shipped
    file."""
    return resolve_file(model, variant(key, VARIANTS).model_file, f"variant {key!r}")

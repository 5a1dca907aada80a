"""Atomic file writes: a temporary file in the same directory, then ``os.replace``.

Whatever a user asked to save is either complete or not there; a crash or Ctrl-C in the
middle never leaves a truncated JSON file that a later run would trust.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any


def write_text(path: str | Path, text: str) -> Path:
    return write_bytes(path, text.encode())


def write_bytes(path: str | Path, data: bytes) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def write_json(path: str | Path, obj: Any) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def write_figure(path: str | Path, fig: Any, **savefig_kw: Any) -> Path:
    """A matplotlib figure, rendered in memory (format from the suffix) then written
    atomically: ``fig.savefig(path)`` itself writes the file in pieces."""
    p = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=p.suffix.lstrip(".") or "png", **savefig_kw)
    return write_bytes(p, buf.getvalue())

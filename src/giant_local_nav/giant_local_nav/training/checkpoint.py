"""Training checkpoints: atomic, self-checking, complete enough to resume bit-for-bit.

File layout: a magic line, the SHA-256 of the payload, then the payload (``torch.save`` of
model and optimiser states, the trainer's counters, the environment with its random
generators). A truncated or altered file fails the hash and is reported, never loaded.
"""

from __future__ import annotations

import hashlib
import io
import pickle
from pathlib import Path
from typing import Any

import torch
from giant_sim.atomic import write_bytes

MAGIC = b"GIANT-CKPT-1\n"


class CheckpointError(RuntimeError):
    """A checkpoint is missing, truncated or corrupt."""


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    buf = io.BytesIO()
    torch.save(payload, buf, pickle_protocol=pickle.HIGHEST_PROTOCOL)
    data = buf.getvalue()
    digest = hashlib.sha256(data).hexdigest().encode()
    return write_bytes(path, MAGIC + digest + b"\n" + data)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError as e:
        raise CheckpointError(f"{p}: checkpoint not found") from e
    if not raw.startswith(MAGIC):
        raise CheckpointError(f"{p}: not a GIANT checkpoint (bad header)")
    head, _, data = raw[len(MAGIC):].partition(b"\n")
    if hashlib.sha256(data).hexdigest().encode() != head:
        raise CheckpointError(f"{p}: checkpoint is corrupt or truncated (SHA-256 mismatch); "
                              "refusing to load it")
    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=False)

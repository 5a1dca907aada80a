"""Training checkpoints: atomic, self-checking, complete enough to resume bit-for-bit.

File layout: a magic line, the SHA-256 of the payload, then the payload: ``torch.save`` of
model and optimiser states, the trainer's counters and the environment with its random
generators, zlib-compressed (the padded world arrays shrink a lot; the file stays small
enough to commit so that a long run can be resumed elsewhere). A truncated or altered file
fails the hash and is reported, never loaded. Files of the first, uncompressed format still
load, and so do files that name their classes by a module path that has since moved
(``MOVED``): a checkpoint must outlive a reorganisation of the code that wrote it.
"""

from __future__ import annotations

import hashlib
import io
import pickle
import types
import zlib
from pathlib import Path
from typing import Any

import torch
from giant_common.atomic import write_bytes

MAGIC_V1 = b"GIANT-CKPT-1\n"
MAGIC = b"GIANT-CKPT-2\n"   # zlib-compressed payload


MOVED = {"giant_local_nav.training": "giant_experiments.training",
         "giant_local_nav.baselines": "giant_experiments.baselines",
         "giant_local_nav.network": "giant_experiments.network",
         "giant_local_nav.drl_nav_network": "giant_experiments.drl_nav_network",
         "giant_sim.geometry": "giant_common.geometry",
         "giant_sim.params": "giant_common.robot"}
"""Old module (or package) -> where its classes live now."""


class CheckpointError(RuntimeError):
    """A checkpoint is missing, truncated or corrupt."""


class _Unpickler(pickle.Unpickler):
    """Finds a class under its old module name at its new home (``MOVED``)."""

    def find_class(self, module: str, name: str) -> Any:
        try:
            return super().find_class(module, name)
        except (ImportError, AttributeError):
            for old, new in MOVED.items():
                if module == old or module.startswith(old + "."):
                    return super().find_class(new + module[len(old):], name)
            raise


_PICKLE = types.SimpleNamespace(Unpickler=_Unpickler, load=pickle.load,
                                __name__="giant_checkpoint_pickle")


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    buf = io.BytesIO()
    torch.save(payload, buf, pickle_protocol=pickle.HIGHEST_PROTOCOL)
    data = zlib.compress(buf.getvalue(), 6)
    digest = hashlib.sha256(data).hexdigest().encode()
    return write_bytes(path, MAGIC + digest + b"\n" + data)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError as e:
        raise CheckpointError(f"{p}: checkpoint not found") from e
    magic = next((m for m in (MAGIC, MAGIC_V1) if raw.startswith(m)), None)
    if magic is None:
        raise CheckpointError(f"{p}: not a GIANT checkpoint (bad header)")
    head, _, data = raw[len(magic):].partition(b"\n")
    if hashlib.sha256(data).hexdigest().encode() != head:
        raise CheckpointError(f"{p}: checkpoint is corrupt or truncated (SHA-256 mismatch); "
                              "refusing to load it")
    if magic == MAGIC:
        data = zlib.decompress(data)
    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=False,
                      pickle_module=_PICKLE)

"""Read the published GA3C-CADRL checkpoint without TensorFlow and store it as a small .npz.

The IROS18 checkpoint ``network_01900000`` ships in the PyPI wheel gym-collision-avoidance
0.0.3 (MIT) under ``gym_collision_avoidance/envs/policies/GA3C_CADRL/checkpoints/IROS18``.
A TensorFlow 1 checkpoint is three files: ``.index`` (a LevelDB-style sorted table mapping
each variable name to a ``BundleEntryProto``: dtype, shape, offset, size, masked CRC32C),
``.data-00000-of-00001`` (the raw little-endian tensors) and ``.meta`` (the ``MetaGraphDef``,
whose graph holds the observation normalisation as two ``Const`` nodes). All three are
decoded here with a few lines of protobuf wire-format parsing, so the conversion is
reproducible with numpy alone and TensorFlow is never a dependency.

This module imports nothing but numpy and the standard library (``ga3c_reference`` imports
it as a plain script inside a throwaway TensorFlow venv)::

    python -m giant_experiments.baselines.ga3c_checkpoint convert --wheel WHEEL --out NPZ
"""

from __future__ import annotations

import argparse
import hashlib
import io
import struct
import sys
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

WHEEL_NAME = "gym_collision_avoidance-0.0.3-py3-none-any.whl"
WHEEL_SHA256 = "bc3c1bf0352c1700ad980b2835b11e46ba9f664a1afd9eae34f722f340d8423b"
CHECKPOINT = "gym_collision_avoidance/envs/policies/GA3C_CADRL/checkpoints/IROS18/network_01900000"

# Variable names in the checkpoint -> keys in our .npz (the Adam slots are not needed).
VARIABLES = {
    "rnn/lstm_cell/kernel": "lstm_kernel", "rnn/lstm_cell/bias": "lstm_bias",
    "layer1/kernel": "layer1_kernel", "layer1/bias": "layer1_bias",
    "layer2/kernel": "layer2_kernel", "layer2/bias": "layer2_bias",
    "fullyconnected1/kernel": "fc1_kernel", "fullyconnected1/bias": "fc1_bias",
    "logits_p/kernel": "policy_kernel", "logits_p/bias": "policy_bias",
    "logits_v/kernel": "value_kernel", "logits_v/bias": "value_bias",
}
# Graph constants: X_normalised = (X - Const) / Const_1; LSTM forget bias; sequence layout.
GRAPH_CONSTANTS = {"Const": "obs_mean", "Const_1": "obs_std",
                   "rnn/while/rnn/lstm_cell/lstm_cell/add/y": "forget_bias",
                   "Reshape/shape": "other_agents_shape"}
_DTYPES = {1: np.float32, 2: np.float64, 3: np.int32, 9: np.int64}
_TABLE_MAGIC = 0xDB4775248B80FB57


class CheckpointError(ValueError):
    """The checkpoint files are not what this reader expects (the message says what)."""


# ---------------------------------------------------------------------- protobuf wire format
def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        b = buf[pos]
        pos += 1
        value |= (b & 0x7F) << shift
        if b < 0x80:
            return value, pos
        shift += 7


def pb_fields(buf: bytes) -> Iterator[tuple[int, int, int | bytes]]:
    """(field number, wire type, value) of every field of a serialised protobuf message."""
    pos = 0
    while pos < len(buf):
        key, pos = _varint(buf, pos)
        field, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(buf, pos)
        elif wire == 1:
            value, pos = buf[pos:pos + 8], pos + 8
        elif wire == 2:
            n, pos = _varint(buf, pos)
            value, pos = buf[pos:pos + n], pos + n
        elif wire == 5:
            value, pos = buf[pos:pos + 4], pos + 4
        else:
            raise CheckpointError(f"unsupported protobuf wire type {wire}")
        yield field, wire, value


def _first(buf: bytes, field: int, default: int | bytes = 0) -> int | bytes:
    return next((v for f, _, v in pb_fields(buf) if f == field), default)


def _shape(tensor_shape: bytes) -> tuple[int, ...]:
    """TensorShapeProto -> tuple (field 2: repeated Dim{size = 1})."""
    return tuple(int(_first(d, 1)) for f, _, d in pb_fields(tensor_shape) if f == 2)


# ---------------------------------------------------------------------- checksums
def _crc32c_table() -> list[int]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


_CRC_TABLE = _crc32c_table()


def masked_crc32c(data: bytes) -> int:
    """TensorFlow's masked CRC32C of ``data`` (what BundleEntryProto.crc32c stores)."""
    crc = 0xFFFFFFFF
    for b in data:
        crc = _CRC_TABLE[(crc ^ b) & 0xFF] ^ (crc >> 8)
    crc ^= 0xFFFFFFFF
    return ((((crc >> 15) | (crc << 17)) & 0xFFFFFFFF) + 0xA282EAD8) & 0xFFFFFFFF


# ---------------------------------------------------------------------- sorted table (.index)
def _block(data: bytes, handle: bytes) -> bytes:
    offset, pos = _varint(handle, 0)
    size, _ = _varint(handle, pos)
    if data[offset + size] != 0:
        raise CheckpointError("compressed table blocks are not supported")
    return data[offset:offset + size]


def _block_entries(block: bytes) -> Iterator[tuple[bytes, bytes]]:
    restarts = struct.unpack_from("<I", block, len(block) - 4)[0]
    end = len(block) - 4 - 4 * restarts
    pos, key = 0, b""
    while pos < end:
        shared, pos = _varint(block, pos)
        unshared, pos = _varint(block, pos)
        size, pos = _varint(block, pos)
        key = key[:shared] + block[pos:pos + unshared]
        pos += unshared
        yield key, block[pos:pos + size]
        pos += size


def read_table(data: bytes) -> dict[str, bytes]:
    """All key -> value entries of a TensorFlow/LevelDB table file (no compression)."""
    if struct.unpack_from("<Q", data, len(data) - 8)[0] != _TABLE_MAGIC:
        raise CheckpointError("not a TensorFlow table file (bad magic number)")
    footer = data[-48:]
    _, pos = _varint(footer, 0)          # metaindex offset (unused)
    _, pos = _varint(footer, pos)        # metaindex size
    index_handle = footer[pos:]
    out: dict[str, bytes] = {}
    for _, handle in _block_entries(_block(data, index_handle)):
        for key, value in _block_entries(_block(data, handle)):
            out[key.decode()] = value
    return out


def read_bundle(index: bytes, shard: bytes, verify: bool = True) -> dict[str, np.ndarray]:
    """Every tensor of a single-shard checkpoint: name -> array (CRC-checked if ``verify``)."""
    tensors = {}
    for name, entry in read_table(index).items():
        if name == "":
            continue                     # the BundleHeaderProto
        fields = {f: v for f, _, v in pb_fields(entry)}
        dtype = _DTYPES.get(int(fields.get(1, 0)))
        if dtype is None:
            raise CheckpointError(f"{name}: unsupported dtype code {fields.get(1)}")
        if int(fields.get(3, 0)) != 0:
            raise CheckpointError(f"{name}: multi-shard checkpoints are not supported")
        offset, size = int(fields.get(4, 0)), int(fields.get(5, 0))
        raw = shard[offset:offset + size]
        if verify and 6 in fields and masked_crc32c(raw) != struct.unpack("<I", fields[6])[0]:
            raise CheckpointError(f"{name}: CRC32C mismatch, the checkpoint is corrupt")
        shape = _shape(fields[2]) if 2 in fields else ()
        tensors[name] = np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder("<")
                                      ).reshape(shape).copy()
    return tensors


# ---------------------------------------------------------------------- graph (.meta)
def _tensor_proto(buf: bytes) -> np.ndarray:
    """TensorProto -> array: tensor_content (4) or float_val (5) / int_val (7) / int64 (10)."""
    fields: dict[int, list] = {}
    for f, w, v in pb_fields(buf):
        fields.setdefault(f, []).append((w, v))
    dtype = _DTYPES.get(int(fields[1][0][1]))
    shape = _shape(fields[2][0][1]) if 2 in fields else ()
    if 4 in fields:
        return np.frombuffer(fields[4][0][1], dtype=dtype).reshape(shape).copy()
    for f, code in ((5, "f"), (7, "i"), (10, "q")):
        if f in fields:
            vals: list = []
            for w, v in fields[f]:
                if w == 2 and code == "f":
                    vals.extend(struct.unpack(f"<{len(v) // 4}f", v))
                elif w == 2:
                    pos = 0
                    while pos < len(v):
                        x, pos = _varint(v, pos)
                        vals.append(x - (1 << 64) if x >= 1 << 63 else x)
                elif w == 5:
                    vals.append(struct.unpack("<f", v)[0])
                else:
                    vals.append(v - (1 << 64) if v >= 1 << 63 else v)
            arr = np.asarray(vals, dtype=dtype)
            return np.broadcast_to(arr, shape).copy() if shape else arr.reshape(())
    raise CheckpointError("TensorProto without values")


def graph_constants(meta: bytes, names: list[str]) -> dict[str, np.ndarray]:
    """Values of the named ``Const`` nodes of a MetaGraphDef (graph_def = 2, node = 1,
    NodeDef: name = 1, op = 2, attr = 5 map<string, AttrValue{tensor = 8}>)."""
    graph = _first(meta, 2, b"")
    found: dict[str, np.ndarray] = {}
    for f, _, node in pb_fields(graph):
        if f != 1:
            continue
        name = _first(node, 1, b"").decode()
        if name not in names or _first(node, 2, b"") != b"Const":
            continue
        for g, _, entry in pb_fields(node):
            if g == 5 and _first(entry, 1, b"") == b"value":
                found[name] = _tensor_proto(_first(_first(entry, 2, b""), 8, b""))
    missing = sorted(set(names) - set(found))
    if missing:
        raise CheckpointError(f"graph has no Const nodes {missing}")
    return found


# ---------------------------------------------------------------------- the GA3C action set
def ga3c_actions() -> np.ndarray:
    """(11, 2) [speed fraction of pref_speed, heading change rad], in the network's output
    order; copied from ``gym_collision_avoidance.envs.policies.GA3C_CADRL.network.Actions``."""
    lo, hi = -np.pi / 6, np.pi / 6 + 0.01
    a = np.mgrid[1.0:1.1:0.5, lo:hi:np.pi / 12].reshape(2, -1).T
    a = np.vstack([a, np.mgrid[0.5:0.6:0.5, lo:hi:np.pi / 6].reshape(2, -1).T])
    return np.vstack([a, np.mgrid[0.0:0.1:0.5, lo:hi:np.pi / 6].reshape(2, -1).T])


# ---------------------------------------------------------------------- conversion
def read_wheel(wheel: str | Path, verify_sha: bool = True) -> tuple[bytes, bytes, bytes, str]:
    """(.index, .data, .meta) bytes of the IROS18 checkpoint inside the wheel, and its sha256."""
    blob = Path(wheel).read_bytes()
    sha = hashlib.sha256(blob).hexdigest()
    if verify_sha and sha != WHEEL_SHA256:
        raise CheckpointError(f"{wheel}: sha256 {sha} is not the one of {WHEEL_NAME} "
                              f"({WHEEL_SHA256}); pass --no-verify to convert anyway")
    with zipfile.ZipFile(io.BytesIO(blob)) as z:
        try:
            files = [z.read(CHECKPOINT + s) for s in
                     (".index", ".data-00000-of-00001", ".meta")]
        except KeyError as e:
            raise CheckpointError(f"{wheel}: no {CHECKPOINT}.* inside") from e
    return files[0], files[1], files[2], sha


def convert(wheel: str | Path, verify_sha: bool = True) -> dict[str, np.ndarray]:
    """The arrays of our .npz: weights, normalisation, action set and provenance."""
    index, shard, meta, sha = read_wheel(wheel, verify_sha)
    tensors = read_bundle(index, shard)
    consts = graph_constants(meta, list(GRAPH_CONSTANTS))
    out: dict[str, np.ndarray] = {}
    for src, dst in VARIABLES.items():
        # This checkpoint was saved with tensor names ("layer1/kernel:0") as keys.
        key = next((k for k in (src, src + ":0") if k in tensors), None)
        if key is None:
            raise CheckpointError(f"checkpoint lacks variable {src}; has {sorted(tensors)}")
        out[dst] = tensors[key].astype(np.float32)
    for src, dst in GRAPH_CONSTANTS.items():
        out[dst] = consts[src]
    out["actions"] = ga3c_actions()
    out["source"] = np.array(f"{WHEEL_NAME} sha256={sha} {CHECKPOINT}")
    if out["lstm_kernel"].shape != (71, 256) or out["layer1_kernel"].shape != (68, 256):
        raise CheckpointError("unexpected layer shapes: "
                              f"{out['lstm_kernel'].shape}, {out['layer1_kernel'].shape}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Convert the IROS18 GA3C-CADRL checkpoint inside "
                                 f"{WHEEL_NAME} into our .npz (numpy only).")
    ap.add_argument("command", choices=["convert"])
    ap.add_argument("--wheel", required=True, help=f"path to {WHEEL_NAME}")
    ap.add_argument("--out", required=True, help="output .npz")
    ap.add_argument("--no-verify", action="store_true", help="skip the wheel's sha256 check")
    a = ap.parse_args(argv)
    arrays = convert(a.wheel, verify_sha=not a.no_verify)
    np.savez_compressed(a.out, **arrays)
    print(f"wrote {a.out}: " + ", ".join(f"{k}{tuple(v.shape)}" for k, v in arrays.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())

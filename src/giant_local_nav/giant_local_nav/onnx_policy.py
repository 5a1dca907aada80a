"""Run-time GIANT policy: an ONNX model executed by onnxruntime (no torch at run time).

Loading validates the model completely, so a wrong file fails at start-up with a message
saying what was expected, not later with an obscure shape error in the control loop:
the file must exist and parse, its inputs must be exactly ``observation.input_names`` of
the variant with the documented shapes (fixed sizes equal, ``batch``/``neighbours`` free),
its output ``action`` (batch, 2), and its ``metadata_props`` must match the configured
observation (layout version, LiDAR beams / field of view / range / frames, horizon, ...).

``cfg`` is the observation layout the model must match: an ``ObservationConfig`` for the
GIANT variants, or a subclass with its own inputs (``baselines.drl_nav.DrlNavLayout``); the
input names are those of ``cfg.input_shapes(variant)``, in order.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import onnxruntime as ort

from giant_local_nav.models import ModelError
from giant_local_nav.observation import OUTPUT_NAME, ObservationConfig


def _fmt(shape: tuple) -> str:
    return "(" + ", ".join(str(d) for d in shape) + ")"


def expected_signature(cfg: ObservationConfig, variant: str) -> str:
    """Human-readable list of the inputs and output a model of ``variant`` must have."""
    ins = ", ".join(f"{n} {_fmt(s)} float32" for n, s in cfg.input_shapes(variant).items())
    return f"inputs {ins}; output {OUTPUT_NAME} (batch, 2) float32"


class OnnxPolicy:
    """The deterministic (mean-action) policy of one model file, batched over robots."""

    def __init__(self, path: str | os.PathLike, cfg: ObservationConfig, variant: str,
                 threads: int = 1) -> None:
        self.path = Path(path)
        self.cfg = cfg
        self.variant = variant
        self.input_names = tuple(cfg.input_shapes(variant))   # checks the variant
        want = expected_signature(cfg, variant)
        if not self.path.is_file():
            raise ModelError(f"model file not found: {self.path} (a {variant!r} model must have "
                             f"{want})")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(str(self.path), sess_options=opts,
                                                providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises several unrelated types for bad files
            raise ModelError(f"{self.path}: not a readable ONNX model ({type(e).__name__}: "
                             f"{str(e).splitlines()[0] if str(e) else ''}); a {variant!r} model "
                             f"must have {want}") from e
        self._check_signature(want)
        meta = self.session.get_modelmeta().custom_metadata_map
        problems = cfg.metadata_mismatches(dict(meta), variant)
        if problems:
            raise ModelError(f"{self.path}: model does not match the configured observation "
                             f"({'; '.join(problems)}); retrain or export it for this layout")
        self.metadata = dict(meta)

    def _check_signature(self, want: str) -> None:
        found_in = {i.name: i for i in self.session.get_inputs()}
        found_out = {o.name: o for o in self.session.get_outputs()}
        got = (", ".join(f"{i.name} {_fmt(tuple(i.shape))} {i.type}" for i in found_in.values())
               + "; outputs " + ", ".join(f"{o.name} {_fmt(tuple(o.shape))}"
                                         for o in found_out.values()))
        problems = []
        missing = [n for n in self.input_names if n not in found_in]
        unexpected = [n for n in found_in if n not in self.input_names]
        if missing or unexpected:
            problems.append(f"input names: missing {missing}, unexpected {unexpected}")
        for name, shape in self.cfg.input_shapes(self.variant).items():
            node = found_in.get(name)
            if node is None:
                continue
            if node.type != "tensor(float)":
                problems.append(f"{name} has type {node.type}")
            if len(node.shape) != len(shape) or any(
                    isinstance(w, int) and g != w or isinstance(w, str) and isinstance(g, int)
                    for g, w in zip(node.shape, shape, strict=False)):
                problems.append(f"{name} has shape {_fmt(tuple(node.shape))}, "
                                f"expected {_fmt(shape)}")
        out = found_out.get(OUTPUT_NAME)
        if out is None:
            problems.append(f"no output named {OUTPUT_NAME!r}")
        elif len(out.shape) != 2 or out.shape[1] != 2:
            problems.append(f"{OUTPUT_NAME} has shape {_fmt(tuple(out.shape))}, expected "
                            "(batch, 2)")
        if problems:
            raise ModelError(f"{self.path}: wrong model interface ({'; '.join(problems)}); "
                             f"a {self.variant!r} model must have {want}; found inputs {got}")

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Mean actions (B, 2) in normalised units for a batch built by ``build_observation``."""
        feed = {n: np.ascontiguousarray(obs[n], dtype=np.float32) for n in self.input_names}
        return self.session.run([OUTPUT_NAME], feed)[0]

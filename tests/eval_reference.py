"""Seeded evaluation episodes whose exact results are stored in ``tests/data/eval_reference.json``.

Why: the evaluation harness is optimised for speed (vectorised trackers, batched policies,
cached maps); an optimisation must never change a result. ``test_eval.py`` reruns these
episodes and compares every robot record and a hash of the whole trajectory bit for bit
with what the code produced before the optimisations.

The GIANT cases use a randomly initialised network exported with a fixed torch seed instead
of the shipped ``giant.onnx``, so that retraining the shipped model does not invalidate the
references; the code path (tracker, observation, ONNX, gating) is the same.

Regenerate (only after a deliberate change of behaviour, and say so in the commit):

    .venv/bin/python tests/eval_reference.py
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data" / "eval_reference.json"

CASES = (
    # method, scenario, agents, seed, neighbours, max_time_s
    ("giant", "circle_eval", 10, 0, "tracker", 20.0),
    ("giant", "doorway_eval", 5, 1, "truth", 12.0),
    ("nh-orca", "random_eval", 10, 2, "truth", 15.0),
    ("ga3c-cadrl", "corridor_eval", 8, 3, "truth", 15.0),
    ("ga3c-cadrl", "random_eval", 10, 4, "tracker", 8.0),
)


def random_giant_model(directory: Path) -> Path:
    """A randomly initialised GIANT actor (torch seed 0) exported to ONNX in ``directory``."""
    import torch
    from giant_experiments.network import ActorCritic, export_onnx

    path = directory / "giant_seed0.onnx"
    if not path.exists():
        torch.manual_seed(0)
        export_onnx(ActorCritic("giant"), path)
    return path


def digest(a: np.ndarray) -> str:
    """SHA-256 of an array's exact bytes (dtype and shape included)."""
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()


def run_case(case: tuple, model_dir: Path) -> dict:
    """One case's results: records, summary and trajectory/status hashes."""
    from giant_experiments.evaluation.harness import EpisodeSpec, run_episode
    from giant_experiments.evaluation.methods import make_policy

    method, scenario, agents, seed, neighbours, max_time = case
    model = random_giant_model(model_dir) if method.startswith("giant") else None
    res = run_episode(make_policy(method, model),
                      EpisodeSpec(scenario, agents, seed, neighbours, "paper", max_time),
                      record=True)
    return {"case": list(case), "records": [r.to_dict() for r in res.records],
            "summary": res.summary, "trajectory_sha256": digest(res.trajectory),
            "statuses_sha256": digest(res.statuses), "steps": int(len(res.trajectory) - 1)}


def main() -> int:
    import tempfile

    from giant_common.atomic import write_json

    with tempfile.TemporaryDirectory() as d:
        out = [run_case(c, Path(d)) for c in CASES]
    write_json(DATA, out)
    print(f"wrote {DATA} ({len(out)} cases)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())

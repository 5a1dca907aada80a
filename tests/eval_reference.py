"""Seeded evaluation episodes whose exact results are stored in ``tests/data/eval_reference.json``.

Why: the evaluation harness is optimised for speed (vectorised trackers, batched policies,
cached maps); an optimisation must never change a result. ``test_eval.py`` reruns these
episodes and compares them with what the code produced before: outcomes, step counts and
the per-step statuses (so every arrival and collision, and when) exactly; poses, times,
lengths and speeds to ``RTOL`` / ``ATOL``.

Why a tolerance and not bit for bit: numpy picks its SIMD kernels by CPU (AVX2 on an AMD
EPYC, AVX-512 on recent Intel), and a reduction summed in another order differs in the last
bit (an ``avg_speed_mps`` of 0.9661957108992583 against ...585). Such differences start at
1e-16 relative and, over the few hundred steps of a case, stay orders of magnitude below
1e-9; a real change of behaviour (one different command on one step moves a robot by about
``v dt`` = 1e-2 m, one A* cell is 5e-2 m) is orders of magnitude above it. The trajectory is
stored as poses every ``TRAJECTORY_STRIDE`` steps (and the last), not as a hash: a hash of
rounded floats still flips whenever a value lies near a rounding boundary.

The GIANT cases use a randomly initialised network exported with a fixed torch seed instead
of the shipped ``giant.onnx``, so that retraining the shipped model does not invalidate the
references; the code path (tracker, observation, ONNX, gating) is the same.

Regenerate (only after a deliberate change of behaviour, and say so in the commit):

    .venv/bin/python tests/eval_reference.py           # refuses if the results changed
    .venv/bin/python tests/eval_reference.py --force   # a deliberate change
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
SAFETY = {"giant": True}
"""Which methods' cases run behind the safety layer: the GIANT cases were stored with the
collision shield and deadlock recovery on (what ``giant`` meant then)."""
RTOL = 1e-9
ATOL = 1e-9      # m, rad, s; for values near zero (see the module docstring for why)
TRAJECTORY_STRIDE = 10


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
    """SHA-256 of an array's exact bytes (dtype and shape included): for integer arrays
    (statuses) only, never for floats (see the module docstring)."""
    assert not np.issubdtype(np.asarray(a).dtype, np.floating), "hash floats only rounded"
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
    safety = SAFETY.get(method, False)
    res = run_episode(make_policy(method, model, safety=safety),
                      EpisodeSpec(scenario, agents, seed, neighbours, "paper", max_time,
                                  safety=safety), record=True)
    rows = sorted({*range(0, len(res.trajectory), TRAJECTORY_STRIDE), len(res.trajectory) - 1})
    return {"case": list(case), "records": [r.to_dict() for r in res.records],
            "summary": res.summary, "trajectory_rows": rows,
            "trajectory": res.trajectory[rows].tolist(),
            "statuses_sha256": digest(res.statuses), "steps": int(len(res.trajectory) - 1)}


def close(a, b) -> bool:
    """Whether two stored values (numbers, or nested lists / dicts of them) agree: strings,
    ints and bools exactly, floats to ``RTOL`` / ``ATOL``."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return (isinstance(a, (int, float)) and isinstance(b, (int, float))
                and bool(np.isclose(a, b, rtol=RTOL, atol=ATOL, equal_nan=True)))
    return a == b


def poses_close(a: np.ndarray, b: np.ndarray) -> bool:
    """(..., 3) poses agree: x, y to the tolerance, heading by its wrapped difference (a
    heading at +pi and one at -pi are the same)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        return False
    dth = np.angle(np.exp(1j * (a[..., 2] - b[..., 2])))
    return bool(np.allclose(a[..., :2], b[..., :2], rtol=RTOL, atol=ATOL)
                and np.all(np.abs(dth) <= ATOL + RTOL * np.pi))


def same_case(got: dict, stored: dict) -> bool:
    """What ``test_eval.py`` checks: one case's results agree with the stored ones."""
    return (got["case"] == stored["case"] and got["steps"] == stored["steps"]
            and got["statuses_sha256"] == stored["statuses_sha256"]
            and [r["outcome"] for r in got["records"]] == [r["outcome"] for r in
                                                           stored["records"]]
            and close(got["records"], stored["records"])
            and close(got["summary"], stored["summary"])
            and got.get("trajectory_rows") == stored.get("trajectory_rows")
            and poses_close(got["trajectory"], stored["trajectory"]))


def main(argv: list[str]) -> int:
    import json
    import tempfile

    from giant_common.atomic import write_json

    with tempfile.TemporaryDirectory() as d:
        out = [run_case(c, Path(d)) for c in CASES]
    if DATA.exists() and "--force" not in argv:
        old = json.loads(DATA.read_text())
        changed = [c["case"] for c, o in zip(out, old, strict=False) if not same_case(c, o)]
        if changed or len(old) != len(out):
            print(f"results differ from {DATA} in {changed or 'the case list'}; not written "
                  "(--force after a deliberate change)", file=sys.stderr)
            return 1
    write_json(DATA, out)
    print(f"wrote {DATA} ({len(out)} cases)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main(sys.argv[1:]))

"""``giant_curve``: development-split learning curves of training runs, side by side.

Each ``giant_train`` run with ``snapshot_every_s > 0`` writes ``<run>/dev_curve.csv``: one row
per actor snapshot with its dev-suite rates (``training.dev_suite``) against the training
wall-clock hours (evaluation time excluded). This tool merges the runs' curves into one CSV,
plots success and collision against hours (one line per run) and answers issue 21's
criterion: is the FIRST run's dev success above the SECOND's at every hour both runs cover?
"Every hour" is checked at every snapshot time of either run inside the hours both runs
cover, each run's curve read linearly between its own snapshots: neither run is compared at
a time it has no measurement around.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path
from typing import Any

import numpy as np
from giant_common.atomic import write_figure, write_json, write_text
from giant_common.provenance import stamp

DEV_CURVE = "dev_curve.csv"
CURVE_FIELDS = ("update", "stage", "robot_steps", "wall_h", "eval_s", "score", "success",
                "collision", "stuck")
"""The dev curve's columns; then one ``success_<cell>`` column per dev-suite cell."""
CELL_PREFIX = "success_"
METRICS = ("success", "score")


def curve_text(rows: list[dict[str, Any]]) -> str:
    """``rows`` as CSV: ``CURVE_FIELDS``, then the other columns in order of appearance."""
    fields = list(CURVE_FIELDS)
    for r in rows:
        fields += [k for k in r if k not in fields]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fields, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def read_curve(path: Path) -> list[dict[str, Any]]:
    """A dev curve's rows (numbers as floats, ``stage`` as text), ordered by wall time.
    FileNotFoundError if it is missing, ValueError if a needed column is."""
    with Path(path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    missing = [k for k in ("wall_h", "success", "collision") if rows and k not in rows[0]]
    if missing:
        raise ValueError(f"{path}: no column(s) {missing}; is it a giant_train dev curve?")

    def num(v: str) -> float:
        return float(v) if v not in ("", None) else float("nan")

    out = [{k: (v if k == "stage" else num(v)) for k, v in r.items()} for r in rows]
    return sorted(out, key=lambda r: r["wall_h"])


def compare(first: list[dict], second: list[dict], metric: str = "success") -> dict[str, Any]:
    """Whether ``first``'s ``metric`` is above ``second``'s at every time both cover (see
    the module docstring). ``above`` is None when the runs share no hours."""
    ta = np.array([r["wall_h"] for r in first])
    tb = np.array([r["wall_h"] for r in second])
    if not len(ta) or not len(tb):
        return {"above": None, "reason": "a run has no snapshots", "times_h": []}
    lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    if lo > hi:
        return {"above": None, "times_h": [],
                "reason": f"no common hours (first {ta[0]:.2f}-{ta[-1]:.2f} h, second "
                          f"{tb[0]:.2f}-{tb[-1]:.2f} h)"}
    times = np.unique(np.concatenate([ta, tb]))
    times = times[(times >= lo) & (times <= hi)]
    va = np.interp(times, ta, [r[metric] for r in first])
    vb = np.interp(times, tb, [r[metric] for r in second])
    margin = va - vb
    worst = int(np.argmin(margin))
    return {"above": bool(np.all(margin > 0)), "metric": metric,
            "times_h": [round(float(t), 4) for t in times],
            "first_values": [round(float(v), 4) for v in va],
            "second_values": [round(float(v), 4) for v in vb],
            "min_margin": round(float(margin[worst]), 4),
            "min_margin_at_h": round(float(times[worst]), 4)}


def plot_runs(runs: list[tuple[str, list[dict]]], path: Path) -> Path | None:
    """Dev success and collision against training hours, one line per (label, rows);
    None where matplotlib is missing."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for label, rows in runs:
        t = [r["wall_h"] for r in rows]
        ax[0].plot(t, [r["success"] for r in rows], marker="o", label=label)
        ax[1].plot(t, [r["collision"] for r in rows], marker="o", label=label)
    for a, name in zip(ax, ("dev success", "dev collision"), strict=True):
        a.set_xlabel("training wall-clock (h)")
        a.set_ylabel(name)
        a.set_ylim(0, 1)
        a.grid(alpha=0.3)
    ax[0].legend()
    fig.tight_layout()
    write_figure(path, fig, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="giant_curve", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", metavar="RUN_DIR",
                    help=f"giant_train output directories (each with {DEV_CURVE})")
    ap.add_argument("--out", required=True, metavar="PREFIX",
                    help="writes PREFIX.csv, PREFIX.png and PREFIX.json, e.g. "
                         "results/train/curves/shipped_vs_paper")
    ap.add_argument("--label", action="append", default=[],
                    help="a run's label, once per run in order (default: the dir's name)")
    ap.add_argument("--metric", choices=METRICS, default="success",
                    help="what 'above' compares (default: dev success)")
    args = ap.parse_args(argv)
    if args.label and len(args.label) != len(args.runs):
        ap.error(f"--label given {len(args.label)} times for {len(args.runs)} runs: give it "
                 "once per run or not at all")
    labels = args.label or [Path(r).resolve().name for r in args.runs]
    if len(set(labels)) != len(labels):
        ap.error(f"labels must differ, got {labels}: use --label")
    runs = []
    for label, run in zip(labels, args.runs, strict=True):
        try:
            runs.append((label, read_curve(Path(run) / DEV_CURVE)))
        except FileNotFoundError:
            print(f"giant_curve: error: {Path(run) / DEV_CURVE} not found (giant_train writes "
                  "it when snapshot_every_s > 0)", file=sys.stderr)
            return 2
        except ValueError as e:
            print(f"giant_curve: error: {e}", file=sys.stderr)
            return 2
    out = Path(args.out)

    def file(suffix: str) -> Path:       # NAME may hold a dot: append, do not replace
        return out.parent / (out.name + suffix)

    merged = [{"label": label, "run_dir": run, **r}
              for (label, rows), run in zip(runs, args.runs, strict=True) for r in rows]
    csv_path = write_text(file(".csv"), curve_text(merged))
    png = plot_runs(runs, file(".png"))
    result: dict[str, Any] = {
        "runs": [{"label": label, "run_dir": run, "snapshots": len(rows),
                  "last_wall_h": rows[-1]["wall_h"] if rows else None}
                 for (label, rows), run in zip(runs, args.runs, strict=True)],
        "files": {"csv": str(csv_path), "png": str(png) if png else None}}
    if len(runs) >= 2:
        (la, a), (lb, b) = runs[:2]
        cmp = compare(a, b, args.metric)
        result["comparison"] = {"first": la, "second": lb, **cmp}
        if cmp["above"] is None:
            print(f"giant_curve: {la} vs {lb}: {cmp['reason']}")
        else:
            word = "above" if cmp["above"] else "NOT above"
            print(f"giant_curve: {la} is {word} {lb} in dev {args.metric} at every hour both "
                  f"cover ({len(cmp['times_h'])} times; smallest margin "
                  f"{cmp['min_margin']:+.3f} at {cmp['min_margin_at_h']:.2f} h)")
    result["provenance"] = stamp(["giant_curve", *argv])
    write_json(file(".json"), result)
    print(f"giant_curve: wrote {csv_path}, {png}, {file('.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The paper's table: the evaluation grid, per-cell results on disk, Markdown/JSON/PNG output.

Each cell (method, safety layer on or off, scenario, agents, neighbour source) is stored as
its own JSON file under ``<out>/cells/`` the moment it finishes (atomically), with every
episode's robot records and the fingerprint of everything its result depends on
(``runner``), so an interrupted ``giant_eval --table`` restarted skips what is done.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from giant_common.atomic import write_figure, write_json, write_text
from giant_common.provenance import distinct
from giant_local_nav.variants import DRL_NAV, GIANT

from giant_common.config import config_dir, load_yaml
from giant_experiments.baselines import GA3C_CADRL, NH_ORCA
from giant_experiments.evaluation.metrics import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    METRIC_KEYS,
    RobotRecord,
    paired_difference,
)

SCENARIO_TITLES = {"circle_eval": "Circle (r 7.5 m)", "doorway_eval": "Doorway",
                   "corridor_eval": "Narrow corridor", "random_eval": "Random (8 obst.)"}
TABLE_METHODS = (NH_ORCA, DRL_NAV.method, GA3C_CADRL, GIANT.method)
"""The paper's four methods; each gets a row in both blocks of the table."""
BLOCKS = ((False, "The methods alone (comparable with the paper)"),
          (True, "With the safety layer (ours; not in the paper)"))
"""Every grid cell runs twice: each method as the paper compares it, and the same method
behind our method-independent safety layer, so that what the layer adds is measured per
method instead of assumed."""
ROW_KEYS = ("method", "safety", "scenario", "agents", "neighbours", "split", "seed", "episodes",
            "robots", *METRIC_KEYS, *(k + "_ci95" for k in METRIC_KEYS), "provenance")


def paper() -> dict:
    """``config/paper_table.yaml``: the grid, the episode counts and the paper's numbers."""
    return load_yaml(config_dir() / "paper_table.yaml")


@dataclass(frozen=True)
class Cell:
    method: str
    scenario: str
    agents: int
    neighbours: str
    safety: bool = False

    @property
    def key(self) -> str:
        base = f"{self.method}__{self.scenario}__{self.agents}__{self.neighbours}"
        return base + ("__safety" if self.safety else "")

    @classmethod
    def of(cls, row: dict) -> Cell:
        """The cell a result row belongs to."""
        return cls(row["method"], row["scenario"], row["agents"], row["neighbours"],
                   bool(row.get("safety", False)))


def grid_cells(methods: list[str], neighbours_for: dict[str, str],
               safety: tuple[bool, ...] = (False, True)) -> list[Cell]:
    """The main grid for ``methods`` in each block of ``safety``, plus the doorway ablation
    (the methods alone; its cells whenever GIANT is among ``methods``: the ablation belongs
    to GIANT's evaluation)."""
    p = paper()
    cells = [Cell(m, s, a, neighbours_for[m], on) for on in safety for m in methods
             for s, counts in p["grid"].items() for a in counts]
    if False not in safety:
        return cells
    ab = p["ablation"]
    wanted = [m for m in ab["methods"] if "giant" in methods or m in methods]
    cells += [Cell(m, ab["scenario"], ab["agents"], neighbours_for[m]) for m in wanted
              if Cell(m, ab["scenario"], ab["agents"], neighbours_for[m]) not in cells]
    return cells


def cell_episodes(cell: Cell, grid: int | None = None, ablation: int | None = None) -> int:
    """Episodes of ``cell``: paper_table.yaml ``episodes`` for a grid cell, ``ablation.
    episodes`` for an ablation cell (the larger for GIANT's doorway cell, which is both);
    ``grid`` / ``ablation`` override them."""
    p = paper()
    ab = p["ablation"]
    n_grid = int(p["episodes"] if grid is None else grid)
    n_ab = int(ab["episodes"] if ablation is None else ablation)
    in_grid = cell.agents in p["grid"].get(cell.scenario, []) and cell.method in TABLE_METHODS
    in_ab = (not cell.safety and cell.method in ab["methods"]
             and (cell.scenario, cell.agents) == (ab["scenario"], ab["agents"]))
    return max(n_grid if in_grid else 0, n_ab if in_ab else 0) or n_grid


def cell_path(out: Path, cell: Cell) -> Path:
    return out / "cells" / f"{cell.key}.json"


def partial_path(out: Path, cell: Cell) -> Path:
    """The episodes of a cell that is not finished yet (resuming loses no episode)."""
    return out / "cells" / f"{cell.key}.partial.json"


def load_cell(out: Path, cell: Cell, episodes: int, seed: int | None = None,
              noise: str | None = None, fingerprint: str | None = None) -> dict | None:
    """A stored cell if it was run with the same episode count (and, when given, the same
    first seed, noise and fingerprint); None when it must be (re)run."""
    p = cell_path(out, cell)
    try:
        row = json.loads(p.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    want = {"episodes": episodes, "seed": seed, "noise": noise, "fingerprint": fingerprint}
    same = all(v is None or row.get(k) == v for k, v in want.items())
    return row if same else None


def save_cell(out: Path, cell: Cell, row: dict) -> None:
    write_json(cell_path(out, cell), row)


def _fmt(v: float | None, pct: bool = True) -> str:
    if v is None or v != v:
        return "n/a"
    return f"{100 * v:.1f}" if pct else f"{v:.2f}"


def _with_ci(r: dict | None, k: str, pct: bool = True) -> str:
    """A metric and its 95 % interval over episodes: ``96.7 [93.1, 99.0]``."""
    v = _fmt(None if r is None else r.get(k), pct)
    ci = None if r is None else r.get(k + "_ci95")
    if v == "n/a" or not ci:
        return v
    return f"{v} [{_fmt(ci[0], pct)}, {_fmt(ci[1], pct)}]"


METRICS = (
    ("success", lambda r: _with_ci(r, "success_rate")),
    ("stuck / collision", lambda r: f"{_with_ci(r, 'stuck_rate')} / "
                                    f"{_with_ci(r, 'collision_rate')}"),
    ("extra time", lambda r: _with_ci(r, "extra_time_s", False)),
    ("avg speed", lambda r: _with_ci(r, "avg_speed_mps", False)),
)
"""The paper's four metric rows: name and how a result row is printed (%, s, m/s), each
figure with its 95 % bootstrap interval over episodes in brackets."""
UNITS = {"success": "%", "stuck / collision": "%", "extra time": "s", "avg speed": "m/s"}


def _paper_value(numbers: dict, metric: str, k: int | None = None) -> str:
    """The paper's figure for ``metric`` (column ``k`` of the main table, or the ablation's
    scalar when None), printed as the paper prints it."""
    def pick(name: str):
        v = numbers[name]
        return v if k is None else v[k]

    if metric == "stuck / collision":
        return f"{pick('stuck')} / {pick('collision')}"
    return str(pick({"success": "success", "extra time": "extra_time",
                     "avg speed": "speed"}[metric]))


def _skipped_lines(skipped: dict[str, str] | None) -> list[str]:
    if not skipped:
        return []
    return ["", "Not evaluated (n/a above):", ""] + [f"- {m}: {why}" for m, why in
                                                      skipped.items()]


def _by_cell(rows: list[dict]) -> dict[tuple, dict]:
    return {(r["method"], bool(r.get("safety", False)), r["scenario"], r["agents"]): r
            for r in rows}


def _about(rows: list[dict]) -> str:
    """What the figures are over: episodes per cell, the seeds and their split, the
    interval."""
    counts = sorted({r["episodes"] for r in rows if r.get("episodes")})
    seeds = sorted({(r.get("split"), r.get("seed")) for r in rows if r.get("seed") is not None})
    where = "; ".join(f"{split or '?'} split, seeds from {s}" for split, s in seeds)
    return ((f"{' / '.join(map(str, counts))} episodes per cell ({where}); " if counts else "")
            + "every rate over all robots of all episodes of a cell. In brackets: the 95 % "
            f"interval, a percentile bootstrap over episodes ({BOOTSTRAP_RESAMPLES} "
            f"resamples, seed {BOOTSTRAP_SEED}; robots of one episode are not independent).")


DIFFERENCE_KEYS = ("success_rate", "collision_rate")
"""The rates whose ablation difference to the full model is reported with its interval."""


def _episodes_by_seed(row: dict) -> dict[int, list[RobotRecord]]:
    return {int(e["seed"]): [RobotRecord(**d) for d in e["records"]]
            for e in row.get("episode_records") or []}


def ablation_differences(rows: list[dict]) -> dict[str, dict]:
    """Per ablated variant: its success and collision rates minus the full model's in the
    ablation cell, on the seeds both ran, with a paired bootstrap 95 % interval
    (``paired_difference``). An interval that excludes 0 says the difference is real at
    that level; one that contains 0 says these episodes cannot tell the two apart."""
    ab = paper()["ablation"]
    by = _by_cell(rows)
    base = by.get((GIANT.method, False, ab["scenario"], ab["agents"]))
    out: dict[str, dict] = {}
    if base is None:
        return out
    for m in ab["methods"]:
        r = by.get((m, False, ab["scenario"], ab["agents"]))
        if m == GIANT.method or r is None:
            continue
        entry: dict = {"versus": GIANT.method}
        for k in DIFFERENCE_KEYS:
            d, ci, n = paired_difference(_episodes_by_seed(r), _episodes_by_seed(base), k)
            entry |= {k: d, k + "_ci95": ci, "episodes": n}
        out[m] = entry
    return out


def _difference(d: dict | None, k: str) -> str:
    """``-4.8 [-8.1, -1.6]`` percentage points; ``-`` for the full model itself."""
    if not d:
        return "-"
    lo, hi = d[k + "_ci95"]
    return f"{100 * d[k]:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}]"


def _ablation_note(diffs: dict[str, dict]) -> list[str]:
    if not diffs:
        return []
    n = sorted({d["episodes"] for d in diffs.values()})
    return ["", "Difference to giant: the variant's rate minus giant's, in percentage points, "
            f"on the same {'/'.join(map(str, n))} seeds, with a paired bootstrap 95 % "
            "interval over episodes; an interval that excludes 0 is a real difference at "
            "that level (`ablation.json`)."]


def write_table(out: Path, rows: list[dict], skipped: dict[str, str] | None = None,
                diffs: dict[str, dict] | None = None) -> Path:
    """``table.md`` (paper layout, one section per block, the paper's GIANT numbers beside
    the methods alone), ``table.json`` (a list of rows, each with ``safety``) and
    ``ablation.json``; ``diffs``: ``ablation_differences(rows)`` if the caller has it."""
    p = paper()
    cols = [(s, a) for s, counts in p["grid"].items() for a in counts]
    by = _by_cell(rows)
    head = "| metric | method | " + " | ".join(f"{SCENARIO_TITLES[s]} {a}" for s, a in cols) + " |"
    sep = "|" + "---|" * (len(cols) + 2)
    lines = ["# GIANT evaluation table", "",
             "Success %; stuck % / collision %; extra time (s); average speed (m/s). "
             + _about(rows) + " `paper` rows are the paper's numbers.", ""]
    g = p["paper"]["giant"]
    for on, title in BLOCKS:
        methods = [m for m in TABLE_METHODS if any(r["method"] == m and
                                                   bool(r.get("safety")) == on for r in rows)
                   or m in (skipped or {})]
        if not methods:
            continue
        lines += [f"## {title}", "", head, sep]
        for metric, fn in METRICS:
            for m in methods:
                vals = [fn(by.get((m, on, s, a))) for s, a in cols]
                lines.append(f"| {metric} | {m} | " + " | ".join(vals) + " |")
            if not on:
                lines.append(f"| {metric} | paper GIANT | " + " | ".join(
                    _paper_value(g, metric, k) for k in range(len(cols))) + " |")
        lines.append("")
    ab = p["ablation"]
    lines += [f"## Ablation ({SCENARIO_TITLES[ab['scenario']]}, {ab['agents']} robots, the "
              "methods alone)", "",
              "| method | episodes | success % | stuck % / collision % | extra time (s) "
              "| avg speed (m/s) | success vs giant (points) | collision vs giant (points) |",
              "|---|---|---|---|---|---|---|---|"]
    diffs = ablation_differences(rows) if diffs is None else diffs
    for m in ab["methods"]:
        r = by.get((m, False, ab["scenario"], ab["agents"]))
        lines.append(f"| {m} | {r['episodes'] if r else '-'} | "
                     + " | ".join(fn(r) for _, fn in METRICS) + " | "
                     + " | ".join(_difference(diffs.get(m), k) for k in DIFFERENCE_KEYS) + " |")
    for m, numbers in ab.get("paper", {}).items():
        lines.append(f"| paper {m} | 250 | " + " | ".join(_paper_value(numbers, metric)
                                                          for metric, _ in METRICS) + " | | |")
    lines += _ablation_note(diffs)
    lines += _skipped_lines(skipped)
    write_text(out / "table.md", "\n".join(lines) + "\n")
    write_json(out / "table.json", [{k: r.get(k) for k in ROW_KEYS} for r in rows])
    ab_rows = [by[m, False, ab["scenario"], ab["agents"]] for m in ab["methods"]
               if (m, False, ab["scenario"], ab["agents"]) in by]
    write_json(out / "ablation.json", {
        "scenario": ab["scenario"], "agents": ab["agents"], "differences": diffs,
        "provenance": distinct(stamp for r in ab_rows for stamp in r.get("provenance") or [])})
    return out / "table.md"


def write_comparison(out: Path, rows: list[dict], skipped: dict[str, str] | None = None,
                     diffs: dict[str, dict] | None = None) -> Path:
    """``table_vs_paper.md``: README-ready, one table per metric and block; in the block of
    the methods alone every cell is "ours [interval] (paper)", the only rows comparable with
    the paper; the safety-layer block has no paper figures (the paper has no such layer);
    then the ablation the same way."""
    p = paper()
    cols = [(s, a) for s, counts in p["grid"].items() for a in counts]
    by = _by_cell(rows)
    head = "| method | " + " | ".join(f"{SCENARIO_TITLES[s]} {a}" for s, a in cols) + " |"
    sep = "|" + "---|" * (len(cols) + 1)
    lines = ["# Our results next to the paper's", "",
             "Only the first block, **the methods alone**, is comparable with the paper: it "
             "runs each method as the paper compares them. The second block puts the same "
             "methods behind our safety layer (LiDAR collision shield and deadlock recovery), "
             "which the paper's methods do not have; it is ours only and has no paper "
             "figures.", "",
             "Each cell: **ours** [95 % interval] (paper). " + _about(rows)
             + " `giant_eval --table` (see `table.md`). n/a: not evaluated.", ""]
    for on, title in BLOCKS:
        lines += [f"# {title}", ""]
        for metric, fn in METRICS:
            lines += [f"## {metric} ({UNITS[metric]})", "", head, sep]
            for m in TABLE_METHODS:
                numbers = None if on else p["paper"].get(m)
                vals = [f"**{fn(by.get((m, on, s, a)))}**"
                        + (f" ({_paper_value(numbers, metric, k)})" if numbers else
                           "" if on else " (-)")
                        for k, (s, a) in enumerate(cols)]
                lines.append(f"| {m} | " + " | ".join(vals) + " |")
            lines.append("")
    ab = p["ablation"]
    lines += [f"## Ablation ({SCENARIO_TITLES[ab['scenario']]}, {ab['agents']} robots, the "
              "methods alone; comparable with the paper's 250 trials)", "",
              "| method | episodes | " + " | ".join(metric for metric, _ in METRICS)
              + " | success vs giant (points) | collision vs giant (points) |",
              "|---|---|" + "---|" * (len(METRICS) + 2)]
    diffs = ablation_differences(rows) if diffs is None else diffs
    for m in ab["methods"]:
        r = by.get((m, False, ab["scenario"], ab["agents"]))
        numbers = ab.get("paper", {}).get(m)
        lines.append(f"| {m} | {r['episodes'] if r else '-'} | " + " | ".join(
            f"**{fn(r)}** (" + (_paper_value(numbers, metric) if numbers else "-") + ")"
            for metric, fn in METRICS) + " | "
            + " | ".join(_difference(diffs.get(m), k) for k in DIFFERENCE_KEYS) + " |")
    lines += _ablation_note(diffs)
    lines += _skipped_lines(skipped)
    write_text(out / "table_vs_paper.md", "\n".join(lines) + "\n")
    return out / "table_vs_paper.md"


def bar_charts(out: Path, rows: list[dict]) -> list[Path]:
    """One PNG per scenario: success rate per method and robot count."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    import numpy as np

    written = []
    for s, counts in paper()["grid"].items():
        methods = [(m, on) for on, _ in BLOCKS for m in TABLE_METHODS
                   if any(r["method"] == m and r["scenario"] == s
                          and bool(r.get("safety")) == on for r in rows)]
        if not methods:
            continue
        fig, ax = plt.subplots(figsize=(6, 3))
        w = 0.8 / len(methods)
        by = _by_cell(rows)
        for k, (m, on) in enumerate(methods):
            cells = [by.get((m, on, s, a)) for a in counts]
            vals = [100 * r["success_rate"] if r else 0.0 for r in cells]
            # the 95 % interval as an error bar (none where a cell is missing)
            err = np.array([[100 * (r["success_rate"] - r["success_rate_ci95"][0]),
                             100 * (r["success_rate_ci95"][1] - r["success_rate"])]
                            if r and r.get("success_rate_ci95") else [0.0, 0.0]
                            for r in cells]).T
            ax.bar(np.arange(len(counts)) + k * w, vals, w, yerr=err, capsize=1.5,
                   label=m + (" + safety" if on else ""), hatch="//" if on else None)
        ax.set_xticks(np.arange(len(counts)) + 0.4 - w / 2, [str(a) for a in counts])
        ax.set_xlabel("robots")
        ax.set_ylabel("success %")
        ax.set_ylim(0, 105)
        ax.set_title(SCENARIO_TITLES[s])
        ax.legend(fontsize=7, loc="lower left")
        fig.tight_layout()
        path = out / f"bars_{s}.png"
        write_figure(path, fig, dpi=80)
        plt.close(fig)
        written.append(path)
    return written

"""The paper's table: the evaluation grid, per-cell results on disk, Markdown/JSON/PNG output.

Each cell (method, scenario, agents, neighbour source) is stored as its own JSON file under
``<out>/cells/`` the moment it finishes (atomically), so an interrupted ``giant_eval --table``
restarted with the same arguments skips the cells already done.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from giant_common.atomic import write_figure, write_json, write_text

from giant_common.config import config_dir, load_yaml

SCENARIO_TITLES = {"circle_eval": "Circle (r 7.5 m)", "doorway_eval": "Doorway",
                   "corridor_eval": "Narrow corridor", "random_eval": "Random (8 obst.)"}
TABLE_METHODS = ("nh-orca", "drl-nav", "ga3c-cadrl", "giant", "giant-no-shield")
"""The paper's four methods, and GIANT's policy without our safety layer (not in the
paper): the full row of what the learned policy does alone, next to the stack as shipped."""
ROW_KEYS = ("method", "scenario", "agents", "neighbours", "episodes", "success_rate",
            "collision_rate", "stuck_rate", "extra_time_s", "avg_speed_mps")


def paper() -> dict:
    """``config/paper_table.yaml``: the grid and the paper's numbers."""
    return load_yaml(config_dir() / "paper_table.yaml")


@dataclass(frozen=True)
class Cell:
    method: str
    scenario: str
    agents: int
    neighbours: str

    @property
    def key(self) -> str:
        return f"{self.method}__{self.scenario}__{self.agents}__{self.neighbours}"

    @classmethod
    def of(cls, row: dict) -> Cell:
        """The cell a result row belongs to."""
        return cls(row["method"], row["scenario"], row["agents"], row["neighbours"])


def grid_cells(methods: list[str], neighbours_for: dict[str, str]) -> list[Cell]:
    """The main grid for ``methods`` plus the doorway ablation (its cells whenever GIANT is
    among ``methods``: the ablation belongs to GIANT's evaluation)."""
    p = paper()
    cells = [Cell(m, s, a, neighbours_for[m]) for m in methods
             for s, counts in p["grid"].items() for a in counts]
    ab = p["ablation"]
    wanted = [m for m in ab["methods"] if "giant" in methods or m in methods]
    cells += [Cell(m, ab["scenario"], ab["agents"], neighbours_for[m]) for m in wanted
              if Cell(m, ab["scenario"], ab["agents"], neighbours_for[m]) not in cells]
    return cells


def cell_path(out: Path, cell: Cell) -> Path:
    return out / "cells" / f"{cell.key}.json"


def partial_path(out: Path, cell: Cell) -> Path:
    """The episodes of a cell that is not finished yet (resuming loses no episode)."""
    return out / "cells" / f"{cell.key}.partial.json"


def load_cell(out: Path, cell: Cell, episodes: int, seed: int | None = None,
              noise: str | None = None, fingerprint: str | None = None) -> dict | None:
    """A stored cell if it was run with the same episode count (and, when given, the same
    first seed, noise and model fingerprint); None when it must be (re)run."""
    p = cell_path(out, cell)
    try:
        row = json.loads(p.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    want = {"episodes": episodes, "seed": seed, "noise": noise, "model_sha256": fingerprint}
    same = all(v is None or row.get(k) == v for k, v in want.items())
    return row if same else None


def save_cell(out: Path, cell: Cell, row: dict) -> None:
    write_json(cell_path(out, cell), row)


def _fmt(v: float | None, pct: bool = True) -> str:
    if v is None or v != v:
        return "n/a"
    return f"{100 * v:.1f}" if pct else f"{v:.2f}"


def _get(r: dict | None, k: str) -> float | None:
    return None if r is None else r.get(k)


METRICS = (
    ("success", lambda r: _fmt(_get(r, "success_rate"))),
    ("stuck / collision", lambda r: f"{_fmt(_get(r, 'stuck_rate'))} / "
                                    f"{_fmt(_get(r, 'collision_rate'))}"),
    ("extra time", lambda r: _fmt(_get(r, "extra_time_s"), False)),
    ("avg speed", lambda r: _fmt(_get(r, "avg_speed_mps"), False)),
)
"""The paper's four metric rows: name and how a result row is printed (%, s, m/s)."""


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


def write_table(out: Path, rows: list[dict], skipped: dict[str, str] | None = None) -> Path:
    """``table.md`` (paper layout, with the paper's GIANT numbers for reference) and
    ``table.json`` (a list of rows). ``skipped``: methods not evaluated and why."""
    p = paper()
    cols = [(s, a) for s, counts in p["grid"].items() for a in counts]
    by = {(r["method"], r["scenario"], r["agents"]): r for r in rows}
    head = "| metric | method | " + " | ".join(f"{SCENARIO_TITLES[s]} {a}" for s, a in cols) + " |"
    sep = "|" + "---|" * (len(cols) + 2)
    lines = ["# GIANT evaluation table", "",
             "Success %; stuck % / collision %; extra time (s); average speed (m/s). Each cell: "
             "all robots of all episodes. `paper` rows are the paper's numbers.", "", head, sep]
    methods = [m for m in TABLE_METHODS if any(r["method"] == m for r in rows)
               or m in (skipped or {})]
    g = p["paper"]["giant"]
    for metric, fn in METRICS:
        for m in methods:
            vals = [fn(by.get((m, s, a))) for s, a in cols]
            lines.append(f"| {metric} | {m} | " + " | ".join(vals) + " |")
        lines.append(f"| {metric} | paper GIANT | " + " | ".join(
            _paper_value(g, metric, k) for k in range(len(cols))) + " |")
    ab = p["ablation"]
    lines += ["", f"## Ablation ({SCENARIO_TITLES[ab['scenario']]}, {ab['agents']} robots)", "",
              "| method | success % | stuck % / collision % | extra time (s) | avg speed (m/s) |",
              "|---|---|---|---|---|"]
    for m in ab["methods"]:
        r = by.get((m, ab["scenario"], ab["agents"]))
        lines.append(f"| {m} | " + " | ".join(fn(r) for _, fn in METRICS) + " |")
    for m, numbers in ab.get("paper", {}).items():
        lines.append(f"| paper {m} | " + " | ".join(_paper_value(numbers, metric)
                                                    for metric, _ in METRICS) + " |")
    lines += _skipped_lines(skipped)
    write_text(out / "table.md", "\n".join(lines) + "\n")
    write_json(out / "table.json", [{k: r.get(k) for k in ROW_KEYS} for r in rows])
    return out / "table.md"


def write_comparison(out: Path, rows: list[dict], skipped: dict[str, str] | None = None
                     ) -> Path:
    """``table_vs_paper.md``: README-ready, one table per metric, every cell "ours (paper)"
    for every method of the paper's table, then the ablation the same way."""
    p = paper()
    cols = [(s, a) for s, counts in p["grid"].items() for a in counts]
    by = {(r["method"], r["scenario"], r["agents"]): r for r in rows}
    head = "| method | " + " | ".join(f"{SCENARIO_TITLES[s]} {a}" for s, a in cols) + " |"
    sep = "|" + "---|" * (len(cols) + 1)
    episodes = sorted({r.get("episodes") for r in rows if r.get("episodes")})
    lines = ["# Our results next to the paper's", "",
             "Each cell: **ours** (paper). Ours: "
             + (f"{', '.join(map(str, episodes))} episodes per cell, " if episodes else "")
             + "all robots of all episodes; `giant_eval --table` (see `table.md`). "
             "n/a: not evaluated.", ""]
    for metric, fn in METRICS:
        unit = {"success": "%", "stuck / collision": "%", "extra time": "s",
                "avg speed": "m/s"}[metric]
        lines += [f"## {metric} ({unit})", "", head, sep]
        for m in TABLE_METHODS:
            numbers = p["paper"].get(m)
            vals = [f"**{fn(by.get((m, s, a)))}** ("
                    + (_paper_value(numbers, metric, k) if numbers else "-") + ")"
                    for k, (s, a) in enumerate(cols)]
            lines.append(f"| {m} | " + " | ".join(vals) + " |")
        lines.append("")
    ab = p["ablation"]
    lines += [f"## Ablation ({SCENARIO_TITLES[ab['scenario']]}, {ab['agents']} robots)", "",
              "| method | " + " | ".join(metric for metric, _ in METRICS) + " |",
              "|---|" + "---|" * len(METRICS)]
    for m in ab["methods"]:
        r = by.get((m, ab["scenario"], ab["agents"]))
        numbers = ab.get("paper", {}).get(m)
        lines.append(f"| {m} | " + " | ".join(
            f"**{fn(r)}** (" + (_paper_value(numbers, metric) if numbers else "-") + ")"
            for metric, fn in METRICS) + " |")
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
        methods = [m for m in TABLE_METHODS if any(r["method"] == m and r["scenario"] == s
                                                   for r in rows)]
        if not methods:
            continue
        fig, ax = plt.subplots(figsize=(6, 3))
        w = 0.8 / len(methods)
        for k, m in enumerate(methods):
            vals = [next((100 * r["success_rate"] for r in rows if r["method"] == m
                          and r["scenario"] == s and r["agents"] == a), 0.0) for a in counts]
            ax.bar(np.arange(len(counts)) + k * w, vals, w, label=m)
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

"""The paper's table: the evaluation grid, per-cell results on disk, Markdown/JSON/PNG output.

Each cell (method, scenario, agents, neighbour source) is stored as its own JSON file under
``<out>/cells/`` the moment it finishes (atomically), so an interrupted ``giant_eval --table``
restarted with the same arguments skips the cells already done.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from giant_sim.atomic import write_json, write_text
from giant_sim.params import config_dir, load_yaml

SCENARIO_TITLES = {"circle_eval": "Circle (r 7.5 m)", "doorway_eval": "Doorway",
                   "corridor_eval": "Narrow corridor", "random_eval": "Random (8 obst.)"}
TABLE_METHODS = ("nh-orca", "drl-nav", "ga3c-cadrl", "giant")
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


def grid_cells(methods: list[str], neighbours_for: dict[str, str]) -> list[Cell]:
    """The main grid for ``methods`` plus the doorway ablation."""
    p = paper()
    cells = [Cell(m, s, a, neighbours_for[m]) for m in methods
             for s, counts in p["grid"].items() for a in counts]
    ab = p["ablation"]
    cells += [Cell(m, ab["scenario"], ab["agents"], neighbours_for[m]) for m in ab["methods"]
              if Cell(m, ab["scenario"], ab["agents"], neighbours_for[m]) not in cells]
    return cells


def cell_path(out: Path, cell: Cell) -> Path:
    return out / "cells" / f"{cell.key}.json"


def load_cell(out: Path, cell: Cell, episodes: int) -> dict | None:
    p = cell_path(out, cell)
    try:
        row = json.loads(p.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return row if row.get("episodes") == episodes else None


def save_cell(out: Path, cell: Cell, row: dict) -> None:
    write_json(cell_path(out, cell), row)


def _fmt(v: float | None, pct: bool = True) -> str:
    if v is None or v != v:
        return "n/a"
    return f"{100 * v:.1f}" if pct else f"{v:.2f}"


def write_table(out: Path, rows: list[dict]) -> Path:
    """``table.md`` (paper layout, with the paper's GIANT numbers for reference) and
    ``table.json`` (a list of rows)."""
    p = paper()
    cols = [(s, a) for s, counts in p["grid"].items() for a in counts]
    by = {(r["method"], r["scenario"], r["agents"]): r for r in rows}
    head = "| metric | method | " + " | ".join(f"{SCENARIO_TITLES[s]} {a}" for s, a in cols) + " |"
    sep = "|" + "---|" * (len(cols) + 2)
    lines = ["# GIANT evaluation table", "",
             "Success %; stuck % / collision %; extra time (s); average speed (m/s). Each cell: "
             "all robots of all episodes. `paper` rows are the paper's numbers.", "", head, sep]
    methods = [m for m in TABLE_METHODS if any(r["method"] == m for r in rows)]

    def line(metric: str, method: str, fn) -> str:
        vals = [fn(by.get((method, s, a))) for s, a in cols]
        return f"| {metric} | {method} | " + " | ".join(vals) + " |"

    def get(r: dict | None, k: str) -> float | None:
        return None if r is None else r.get(k)

    for metric, fn in (
            ("success", lambda r: _fmt(get(r, "success_rate"))),
            ("stuck / collision", lambda r: f"{_fmt(get(r, 'stuck_rate'))} / "
                                            f"{_fmt(get(r, 'collision_rate'))}"),
            ("extra time", lambda r: _fmt(get(r, "extra_time_s"), False)),
            ("avg speed", lambda r: _fmt(get(r, "avg_speed_mps"), False))):
        for m in methods:
            lines.append(line(metric, m, fn))
        key = {"success": "success", "extra time": "extra_time", "avg speed": "speed"}
        g = p["paper"]["giant"]
        if metric in key:
            vals = g[key[metric]]
            lines.append(f"| {metric} | paper GIANT | " + " | ".join(str(v) for v in vals) + " |")
        else:
            lines.append("| stuck / collision | paper GIANT | " + " | ".join(
                f"{s} / {c}" for s, c in zip(g["stuck"], g["collision"], strict=True)) + " |")
    ab = p["ablation"]
    lines += ["", f"## Ablation ({SCENARIO_TITLES[ab['scenario']]}, {ab['agents']} robots)", "",
              "| method | success % | collision % | stuck % | extra time (s) |",
              "|---|---|---|---|---|"]
    for m in ab["methods"]:
        r = by.get((m, ab["scenario"], ab["agents"]))
        lines.append(f"| {m} | {_fmt(get(r, 'success_rate'))} | {_fmt(get(r, 'collision_rate'))}"
                     f" | {_fmt(get(r, 'stuck_rate'))} | {_fmt(get(r, 'extra_time_s'), False)} |")
    write_text(out / "table.md", "\n".join(lines) + "\n")
    write_json(out / "table.json", [{k: r.get(k) for k in ROW_KEYS} for r in rows])
    return out / "table.md"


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
        fig.savefig(path, dpi=80)
        plt.close(fig)
        written.append(path)
    return written

"""Running many evaluation episodes on worker processes: one cell, or the paper's whole table.

Every episode is an independent ``Job`` (method, model, episode spec); the jobs of ALL the
table's cells go into ONE process pool, heaviest first, so that no worker idles at the end
of each cell waiting for the slowest episode (with 2 workers and ~50 cells that idling alone
cost minutes). Results come back as they finish:

* each finished episode is added to its cell's ``cells/<key>.partial.json`` (atomically), so
  an interrupted ``giant_eval --table`` restarted with the same arguments loses at most the
  episodes that were running; a cell whose episodes are all done is written to
  ``cells/<key>.json`` and its partial file removed;
* a finished cell is scored and the table files are rewritten at once.

A method whose model is missing (an ablation not trained yet, DRL-Nav before its model is
shipped) is reported up front and in ``table.md`` and skipped; the other cells still run.
Workers build a fresh policy per episode (cheap next to an episode) so that nothing carries
over from one episode to the next.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from giant_common.atomic import write_json

from giant_experiments.evaluation.harness import EpisodeSpec, protocol, run_episode
from giant_experiments.evaluation.methods import make_policy
from giant_experiments.evaluation.metrics import RobotRecord, aggregate
from giant_experiments.evaluation.table import (
    Cell,
    bar_charts,
    grid_cells,
    load_cell,
    paper,
    partial_path,
    save_cell,
    write_comparison,
    write_table,
)

TRACKER_COST = 3.0
"""Rough cost of a robot-step with LiDAR trackers relative to one without; only orders the
jobs (heaviest first), never changes a result."""


@dataclass(frozen=True)
class Job:
    """One episode to run. ``key`` names what it belongs to (a table cell, a GIF)."""

    key: str
    method: str
    model: str | None
    spec: EpisodeSpec
    record: bool = False

    @property
    def cost(self) -> float:
        """Relative expected run time, for ordering."""
        n = self.spec.agents or 10
        return n * (TRACKER_COST if self.spec.neighbours == "tracker" else 1.0)


def run_job(job: Job) -> dict:
    """Run one job (in a worker); exceptions come back as ``{"error": ...}``, not raised, so
    one broken episode does not take the other cells down."""
    out: dict = {"key": job.key, "seed": job.spec.seed, "method": job.method}
    cpu = time.process_time()
    try:
        res = run_episode(make_policy(job.method, job.model), job.spec, record=job.record)
    except Exception as e:  # noqa: BLE001 - reported per job by the caller
        out["error"] = f"{type(e).__name__}: {e}"
        return out
    # CPU time as well as wall time: on a loaded machine it is the better guide to how long
    # the episode takes on a quiet one.
    out.update(summary=res.summary, records=[r.to_dict() for r in res.records],
               wall_s=res.wall_s, cpu_s=time.process_time() - cpu, method=res.method)
    if job.record:
        out.update(trajectory=res.trajectory, statuses=res.statuses)
    return out


def run_jobs(jobs: Iterable[Job], workers: int) -> Iterator[dict]:
    """``run_job`` results in completion order; ``workers`` > 1 runs them on processes,
    heaviest first. Interrupting the iteration (Ctrl-C) cancels what has not started."""
    jobs = sorted(jobs, key=lambda j: -j.cost)
    if workers <= 1:
        for j in jobs:
            yield run_job(j)
        return
    pool = ProcessPoolExecutor(workers)
    try:
        pending = {pool.submit(run_job, j) for j in jobs}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def unavailable(method: str, model: str | None = None) -> str | None:
    """Why ``method`` cannot be evaluated (missing or unreadable model, missing module), or
    None when it can."""
    try:
        make_policy(method, model)
    except (FileNotFoundError, ImportError, RuntimeError, ValueError, OSError) as e:
        return f"{type(e).__name__}: {e}"
    return None


def model_fingerprint(method: str, model: str | None = None) -> str:
    """SHA-256 (first 16 hex digits) of the method's model file ("" when it has none) and the
    harness protocol (``harness.protocol``) and the method's own settings: a cell stored with
    another model, under other replanning / path-tracking rules or with the shield set
    otherwise, must not be reused."""
    policy = make_policy(method, model)
    path = getattr(policy, "path", None)
    digest = ("" if path is None or not Path(path).is_file()
              else hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16])
    settings = getattr(policy, "settings", "")          # e.g. GIANT's collision shield
    return f"{digest}|{protocol()}" + (f";{settings}" if settings else "")


def cell_fingerprint(method_fingerprint: str, cell: Cell, seed: int) -> str:
    """The method's fingerprint plus a digest of the cell's first layout (walls, obstacles,
    starts, goals of episode ``seed``): a cell stored before a scenario generator changed
    must be rerun, not reused."""
    from giant_sim.scenarios import load_scenario

    sc = load_scenario(cell.scenario, agents=cell.agents, seed=seed)
    h = hashlib.sha256()
    for a in (sc.geometry.segments, sc.geometry.discs, sc.starts, sc.goals):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return f"{method_fingerprint}|layout={h.hexdigest()[:12]}"


def cell_row(method: str, scenario: str, agents: int | None, neighbours: str, noise: str,
             seed: int, episodes: list[dict], fingerprint: str = "") -> dict:
    """The aggregate row of a cell from its episode results (ordered by seed)."""
    episodes = sorted(episodes, key=lambda r: r["seed"])
    recs = [RobotRecord(**d) for r in episodes for d in r["records"]]
    return {"method": method, "scenario": scenario, "agents": agents, "neighbours": neighbours,
            "noise": noise, "episodes": len(episodes), "seed": seed, **aggregate(recs),
            "model_sha256": fingerprint,
            "episode_records": [{k: v for k, v in r.items() if k not in ("records", "key")}
                                for r in episodes]}


def run_cell(method: str, model: str | None, scenario: str, agents: int | None,
             episodes: int, seed: int, neighbours: str, noise: str, workers: int,
             progress: bool = True, label: str = "") -> dict:
    """Run ``episodes`` episodes (seeds ``seed`` .. ``seed + episodes - 1``); returns the
    aggregate row plus per-episode records. Raises for an unknown method or missing model
    (before any worker starts) and for a failed episode."""
    from tqdm import tqdm

    make_policy(method, model)  # fail fast (unknown method, missing model) before forking
    jobs = [Job(label, method, model, EpisodeSpec(scenario, agents, seed + k, neighbours, noise))
            for k in range(episodes)]
    results: list[dict] = []
    with tqdm(total=episodes, desc=label or f"{method} {scenario} {agents}",
              disable=not progress, leave=False, dynamic_ncols=True) as bar:
        for r in run_jobs(jobs, workers):
            if "error" in r:
                raise RuntimeError(f"episode seed {r['seed']} failed: {r['error']}")
            results.append(r)
            agg = aggregate([RobotRecord(**d) for x in results for d in x["records"]])
            bar.set_postfix(succ=f"{agg['success_rate']:.2f}", coll=f"{agg['collision_rate']:.2f}")
            bar.update(1)
    return cell_row(method, scenario, agents, neighbours, noise, seed, results)


def run_table(out: Path, methods: list[str], neighbours_for: dict[str, str], episodes: int,
              seed: int, noise: str, workers: int, gif: bool = True, progress: bool = True,
              log: Callable[[str], None] | None = None) -> tuple[list[dict], list[str]]:
    """Run (or resume) the paper's grid for ``methods`` plus the doorway ablation, writing
    ``table.md``, ``table.json``, ``table_vs_paper.md``, ``bars_*.png`` and one GIF per
    scenario (GIANT, the middle robot count) under ``out``.

    Returns (rows, problems): problems name skipped methods and failed episodes or GIFs.
    """
    from tqdm import tqdm

    say = log or (lambda m: print(f"giant_eval: {m}", file=sys.stderr))
    cells = grid_cells(methods, neighbours_for)
    order = {c.key: k for k, c in enumerate(cells)}
    skipped: dict[str, str] = {}
    prints: dict[str, str] = {}
    for m in dict.fromkeys(c.method for c in cells):
        why = unavailable(m)
        if why is None:
            prints[m] = model_fingerprint(m)
        else:
            skipped[m] = why
            say(f"skipping {m}: {why}")
    rows: list[dict] = []
    partial: dict[str, list[dict]] = {}
    jobs: list[Job] = []
    cell_prints: dict[str, str] = {}       # per cell, once: it lays out a scenario
    for cell in cells:
        if cell.method in skipped:
            continue
        fp = cell_prints[cell.key] = cell_fingerprint(prints[cell.method], cell, seed)
        row = load_cell(out, cell, episodes, seed=seed, noise=noise, fingerprint=fp)
        if row is not None:
            rows.append(row)
            continue
        done = _load_partial(partial_path(out, cell), seed, noise, fp, episodes)
        have = {r["seed"] for r in done}
        todo = [s for s in range(seed, seed + episodes) if s not in have]
        if not todo:
            rows.append(_finish(out, cell, done, seed, noise, fp))
            continue
        partial[cell.key] = done
        jobs += [Job(cell.key, cell.method, None,
                     EpisodeSpec(cell.scenario, cell.agents, s, cell.neighbours, noise))
                 for s in todo]
    gif_agents: dict[str, int] = {}
    gif_prints: dict[str, str] = {}
    if gif and "giant" in methods and "giant" not in skipped:
        for scenario, counts in paper()["grid"].items():
            agents = counts[len(counts) // 2]
            cell = Cell("giant", scenario, agents, neighbours_for["giant"])
            fp = cell_prints.get(cell.key) or cell_fingerprint(prints["giant"], cell, seed)
            # a GIF is redrawn when the model, the rules or the layout changed, like a cell
            if _gif_print(out, scenario) != fp:
                gif_agents[scenario], gif_prints[scenario] = agents, fp
                jobs.append(Job(f"gif:{scenario}", "giant", None, EpisodeSpec(
                    scenario, agents, seed, neighbours_for["giant"], noise), record=True))

    def publish() -> list[dict]:
        ordered = sorted(rows, key=lambda r: order.get(Cell.of(r).key, len(order)))
        write_table(out, ordered, skipped)
        write_comparison(out, ordered, skipped)
        return ordered

    problems = [f"{m}: {why}" for m, why in skipped.items()]
    publish()
    by_key = {c.key: c for c in cells}
    t0 = time.perf_counter()
    say(f"{len(rows)} cells already done; running {len(jobs)} episodes on {workers} worker(s)")
    with tqdm(total=len(jobs), desc="table", disable=not progress, dynamic_ncols=True,
              unit="ep") as bar:
        for r in run_jobs(jobs, workers):
            bar.update(1)
            key = r["key"]
            if "error" in r:
                problems.append(f"{key} seed {r['seed']}: {r['error']}")
                say(f"{key} seed {r['seed']} failed: {r['error']}")
                continue
            if key.startswith("gif:"):
                _render(out, key[4:], gif_agents[key[4:]], r)
                write_json(out / f"{key[4:]}.gif.json", {"fingerprint": gif_prints[key[4:]]})
                continue
            cell, done = by_key[key], partial[key]
            done.append(r)
            fp = cell_prints[cell.key]
            if len(done) < episodes:
                write_json(partial_path(out, cell), {"seed": seed, "noise": noise,
                                                     "model_sha256": fp, "episodes": done})
                continue
            rows.append(_finish(out, cell, partial.pop(key), seed, noise, fp))
            bar.set_postfix_str(f"{key}: success {rows[-1]['success_rate']:.2f}")
            publish()
    problems += [f"{k}: incomplete" for k in partial]
    ordered = publish()
    bar_charts(out, ordered)
    say(f"table of {len(rows)} cells; {len(jobs)} episodes run in "
        f"{time.perf_counter() - t0:.0f} s -> {out / 'table.md'}")
    return ordered, problems


def _gif_print(out: Path, scenario: str) -> str | None:
    """The fingerprint a scenario's GIF was drawn under (None: no GIF, or one without)."""
    if not (out / f"{scenario}.gif").exists():
        return None
    try:
        return json.loads((out / f"{scenario}.gif.json").read_text()).get("fingerprint")
    except (FileNotFoundError, json.JSONDecodeError, AttributeError):
        return None


def _load_partial(path: Path, seed: int, noise: str, fingerprint: str,
                  episodes: int) -> list[dict]:
    """Episodes of an interrupted cell run with the same seed, noise and model."""
    try:
        d = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return []
    if (d.get("seed"), d.get("noise"), d.get("model_sha256")) != (seed, noise, fingerprint):
        return []
    return [r for r in d.get("episodes", []) if seed <= r.get("seed", -1) < seed + episodes]


def _finish(out: Path, cell: Cell, episodes: list[dict], seed: int, noise: str,
            fingerprint: str) -> dict:
    """Score a complete cell, store it and drop its partial file."""
    row = cell_row(cell.method, cell.scenario, cell.agents, cell.neighbours, noise, seed,
                   episodes, fingerprint)
    save_cell(out, cell, row)
    partial_path(out, cell).unlink(missing_ok=True)
    return row


def _render(out: Path, scenario: str, agents: int, r: dict) -> None:
    from giant_common.robot import shared_params
    from giant_sim.render import render_gif
    from giant_sim.scenarios import load_scenario

    sc = load_scenario(scenario, agents=agents, seed=r["seed"])
    render_gif(out / f"{scenario}.gif", sc.geometry, np.asarray(r["trajectory"]), sc.goals,
               shared_params().robot.radius, np.asarray(r["statuses"]))

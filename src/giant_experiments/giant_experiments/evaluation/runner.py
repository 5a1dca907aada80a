"""Running many evaluation episodes on worker processes: one cell, or the paper's whole table.

Every episode is an independent ``Job`` (method, model, episode spec); the jobs of ALL the
table's cells go into ONE process pool, heaviest first, so that no worker idles at the end
of each cell waiting for the slowest episode (with 2 workers and ~50 cells that idling alone
cost minutes). Results come back as they finish:

* each finished episode is added to its cell's ``cells/<key>.partial.json`` (atomically), so
  an interrupted ``giant_eval --table`` restarted with the same arguments loses at most the
  episodes that were running; a cell whose episodes are all done is written to
  ``cells/<key>.json`` and its partial file removed;
* a finished cell is scored (with bootstrap intervals over its episodes) and the table files
  are rewritten at once.

Stored episodes are reused, by seed, only under the same fingerprint (``cell_fingerprint``):
the method's whole resolved configuration and model file, the safety layer's, the episode
rules, the scenario file and the generator code. A cell stored with more episodes than asked
serves the first ones; one with fewer runs only the missing seeds.

A method whose model is missing (an ablation not trained yet, DRL-Nav before its model is
shipped) is reported up front and in ``table.md`` and skipped; the other cells still run.
Workers build a fresh policy per episode (cheap next to an episode) so that nothing carries
over from one episode to the next.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from giant_common.atomic import write_json
from giant_common.provenance import distinct, stamp
from giant_common.robot import shared_params

from giant_experiments.evaluation.harness import EpisodeSpec, protocol, run_episode
from giant_experiments.evaluation.methods import GIANT_METHODS, make_policy
from giant_experiments.evaluation.metrics import (
    RobotRecord,
    aggregate,
    bootstrap_intervals,
    collision_partners,
)
from giant_experiments.evaluation.splits import TEST_FIRST_SEED, split_of
from giant_experiments.evaluation.table import (
    Cell,
    ablation_differences,
    bar_charts,
    cell_episodes,
    cell_path,
    grid_cells,
    load_cell,
    paper,
    partial_path,
    save_cell,
    write_comparison,
    write_table,
)

EVALUATION_VERSION = 2
"""Part of every cell's fingerprint. Bump it when a change to the harness, the metrics or a
method's code changes results without changing any configuration the fingerprint reads, so
that no stored cell from before is reused."""
GENERATOR_MODULES = ("giant_sim.scenarios", "giant_sim.occupancy", "giant_sim.mapfile",
                     "giant_common.geometry")
"""The code that lays out a scenario (generators, validation, clearance): its source is part
of every cell's fingerprint."""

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
        res = run_episode(make_policy(job.method, job.model, safety=job.spec.safety), job.spec,
                          record=job.record)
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


def one_blas_thread() -> None:
    """Worker initializer: one BLAS thread per worker process. The workers already take one
    core each; the methods' small matrix products (GA3C-CADRL's network, the trackers'
    filters) run slower, not faster, when OpenBLAS spreads them over the cores the other
    workers use (its threads spin-wait for each other)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")


def run_jobs(jobs: Iterable[Job], workers: int) -> Iterator[dict]:
    """``run_job`` results in completion order; ``workers`` > 1 runs them on processes,
    heaviest first. Interrupting the iteration (Ctrl-C) cancels what has not started.
    Each result carries the ``provenance`` stamp of this run (machine, date, commit)."""
    jobs = sorted(jobs, key=lambda j: -j.cost)
    run = stamp()
    if workers <= 1:
        for j in jobs:
            yield run_job(j) | {"provenance": run}
        return
    pool = ProcessPoolExecutor(workers, initializer=one_blas_thread)
    try:
        pending = {pool.submit(run_job, j) for j in jobs}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result() | {"provenance": run}
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def unavailable(method: str, model: str | None = None, safety: bool = False) -> str | None:
    """Why ``method`` cannot be evaluated (missing or unreadable model, missing module), or
    None when it can."""
    try:
        make_policy(method, model, safety=safety)
    except (FileNotFoundError, ImportError, RuntimeError, ValueError, OSError, TypeError) as e:
        return f"{type(e).__name__}: {e}"
    return None


def _file_sha(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def resolved(obj, depth: int = 6, _seen: frozenset = frozenset()):
    """A JSON-able image of everything ``obj`` holds that can change what it computes:
    dataclasses (every field), numbers, strings, containers, numpy arrays (their SHA-256),
    the content hash of every existing file a string or path names, and, ``depth`` levels
    deep, the attributes of the project's own objects (classes from ``giant_*`` modules).
    Anything else (an ONNX session, an RVO2 simulator) is named by its type: what it
    computes comes from the parameters and model files it was built from, which are here.
    """
    if isinstance(obj, (bool, int, float)) or obj is None:
        return obj
    if isinstance(obj, (str, Path)):
        text = str(obj)
        try:
            is_file = 0 < len(text) < 4096 and Path(text).is_file()
        except OSError:
            is_file = False
        return {"path": text, "sha256": _file_sha(text)} if is_file else text
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return f"ndarray{a.dtype}{a.shape}:" + hashlib.sha256(a.tobytes()).hexdigest()[:16]
    if id(obj) in _seen or depth < 0:
        return f"<{type(obj).__qualname__}>"
    seen = _seen | {id(obj)}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: resolved(getattr(obj, f.name), depth, seen)
                for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): resolved(v, depth, seen) for k, v in sorted(obj.items(), key=str)}
    if isinstance(obj, (list, tuple, set, frozenset)):
        items = sorted(obj, key=repr) if isinstance(obj, (set, frozenset)) else obj
        return [resolved(v, depth, seen) for v in items]
    if type(obj).__module__.startswith("giant") and hasattr(obj, "__dict__"):
        return {"type": type(obj).__qualname__,
                **{k: resolved(v, depth - 1, seen) for k, v in sorted(vars(obj).items())
                   if not inspect.isroutine(v)}}
    return f"<{type(obj).__qualname__}>"


def digest(fingerprint: dict) -> str:
    """A short stable hash of a fingerprint dict (what a stored cell is compared by)."""
    text = json.dumps(fingerprint, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def method_fingerprint(method: str, model: str | None = None, safety: bool = False,
                       neighbours: str = "truth") -> dict:
    """Everything a method's episodes depend on besides the scenario: the method as built
    (``resolved``: its whole resolved configuration, safety layer included, and the content
    of its model files; local_nav.yaml's parameters for GIANT and the safety layer), the
    episode rules (``harness.protocol``: planner, replanning, path
    window), the shared robot / simulator parameters, the trackers' parameters when it sees
    neighbours through them, and ``EVALUATION_VERSION``."""
    from giant_sim.params import sim_params

    policy = make_policy(method, model, safety=safety)
    path = getattr(policy, "path", None)
    fp = {"method": method, "safety": bool(safety), "neighbours": neighbours,
          "model_sha256": _file_sha(path) if path and Path(path).is_file() else "",
          "policy": resolved(policy), "protocol": protocol(),
          "robot": resolved(shared_params()), "sim": resolved(sim_params()),
          "evaluation_version": EVALUATION_VERSION}
    if safety or method in GIANT_METHODS:
        # GIANT's navigator reads local_nav.yaml when an episode starts, not when it is
        # built, so ``resolved(policy)`` may not see it yet; the safety layer reads it too.
        from giant_local_nav.params import local_nav_params

        fp["local_nav"] = resolved(local_nav_params())
    if neighbours == "tracker":
        from giant_tracker.params import load_params

        fp["tracker"] = resolved(load_params())
    return fp


def generator_source_sha() -> str:
    """SHA-256 of the source of ``GENERATOR_MODULES``."""
    import importlib

    h = hashlib.sha256()
    for name in GENERATOR_MODULES:
        h.update(Path(importlib.import_module(name).__file__).read_bytes())
    return h.hexdigest()[:16]


def scenario_file(name: str) -> Path:
    """The YAML file ``load_scenario(name)`` reads."""
    from giant_sim.scenarios import scenario_dir

    path = Path(name)
    return path if path.suffix in (".yaml", ".yml") else scenario_dir() / f"{name}.yaml"


def cell_fingerprint(method_fp: dict, cell: Cell, seed: int, noise: str = "paper") -> dict:
    """The method's fingerprint plus the cell: its scenario file's content, the generator
    code, a digest of the layout of episode ``seed`` (walls, obstacles, starts, goals; it
    catches what the generator reads from elsewhere) and the noise mode."""
    from giant_sim.scenarios import load_scenario

    sc = load_scenario(cell.scenario, agents=cell.agents, seed=seed)
    h = hashlib.sha256()
    for a in (sc.geometry.segments, sc.geometry.discs, sc.starts, sc.goals):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return {**method_fp, "scenario": cell.scenario, "agents": cell.agents,
            "scenario_sha256": _file_sha(scenario_file(cell.scenario)),
            "generator_sha256": generator_source_sha(), "layout": h.hexdigest()[:16],
            "noise": noise}


def cell_row(method: str, scenario: str, agents: int | None, neighbours: str, noise: str,
             seed: int, episodes: list[dict], fingerprint: str = "", safety: bool = False
             ) -> dict:
    """The aggregate row of a cell from its episode results (ordered by seed), with a 95 %
    bootstrap interval over episodes for every metric and each episode's robot records."""
    episodes = sorted(episodes, key=lambda r: r["seed"])
    per_episode = [[RobotRecord(**d) for d in r["records"]] for r in episodes]
    recs = [x for e in per_episode for x in e]
    splits = {split_of(r["seed"]) for r in episodes}
    return {"method": method, "safety": bool(safety), "scenario": scenario, "agents": agents,
            "neighbours": neighbours, "noise": noise,
            "split": splits.pop() if len(splits) == 1 else "mixed",
            "episodes": len(episodes), "seed": seed, **aggregate(recs),
            **bootstrap_intervals(per_episode), "collisions_with": collision_partners(recs),
            "fingerprint": fingerprint,
            # the stamps of the runs (machine, date, commit) that computed its episodes
            "provenance": distinct(r.get("provenance") for r in episodes),
            "episode_records": [{k: v for k, v in r.items() if k != "key"} for r in episodes]}


def run_cell(method: str, model: str | None, scenario: str, agents: int | None,
             episodes: int, seed: int, neighbours: str, noise: str, workers: int,
             progress: bool = True, label: str = "", safety: bool = False) -> dict:
    """Run ``episodes`` episodes (seeds ``seed`` .. ``seed + episodes - 1``); returns the
    aggregate row plus per-episode records. Raises for an unknown method or missing model
    (before any worker starts) and for a failed episode."""
    from tqdm import tqdm

    make_policy(method, model, safety=safety)  # fail fast (unknown method, missing model)
    jobs = [Job(label, method, model, EpisodeSpec(scenario, agents, seed + k, neighbours, noise,
                                                  safety=safety))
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
    return cell_row(method, scenario, agents, neighbours, noise, seed, results, safety=safety)


def run_table(out: Path, methods: list[str], neighbours_for: dict[str, str],
              episodes: int | None = None, seed: int = TEST_FIRST_SEED, noise: str = "paper",
              workers: int = 2, gif: bool = True, progress: bool = True,
              log: Callable[[str], None] | None = None, ablation_episodes: int | None = None,
              safety: tuple[bool, ...] = (False, True), run: bool = True
              ) -> tuple[list[dict], list[str]]:
    """Run (or resume) the paper's grid for ``methods`` in each block of ``safety`` (the
    methods alone, with the safety layer) plus the doorway ablation, writing ``table.md``,
    ``table.json``, ``table_vs_paper.md``, ``bars_*.png`` and one GIF per scenario (GIANT
    alone, the middle robot count) under ``out``. Cell k's episodes use seeds ``seed`` ..
    ``seed + n - 1``, n from ``cell_episodes`` (paper_table.yaml unless ``episodes`` /
    ``ablation_episodes`` override it).

    ``run=False`` only writes the tables from the cells already stored (no episode runs).

    Returns (rows, problems): problems name skipped methods and failed episodes or GIFs.
    """
    from tqdm import tqdm

    say = log or (lambda m: print(f"giant_eval: {m}", file=sys.stderr))
    cells = grid_cells(methods, neighbours_for, safety)
    order = {c.key: k for k, c in enumerate(cells)}
    wanted = {c.key: cell_episodes(c, episodes, ablation_episodes) for c in cells}
    skipped: dict[str, str] = {}
    prints: dict[tuple, dict] = {}
    for m, on, nb in dict.fromkeys((c.method, c.safety, c.neighbours) for c in cells):
        name = m + (" (safety layer)" if on else "")
        why = unavailable(m, safety=on)
        if why is None:
            prints[m, on, nb] = method_fingerprint(m, None, on, nb)
        else:
            skipped[name] = why
            say(f"skipping {name}: {why}")
    rows: list[dict] = []
    partial: dict[str, list[dict]] = {}
    jobs: list[Job] = []
    cell_prints: dict[str, str] = {}       # per cell, once: it lays out a scenario
    for cell in cells:
        if (cell.method, cell.safety, cell.neighbours) not in prints:
            continue
        fp = cell_prints[cell.key] = digest(cell_fingerprint(
            prints[cell.method, cell.safety, cell.neighbours], cell, seed, noise))
        row = load_cell(out, cell, wanted[cell.key], seed=seed, noise=noise, fingerprint=fp)
        if row is not None:                    # exactly this cell: reused as stored
            rows.append(row)
            continue
        seeds = range(seed, seed + wanted[cell.key])
        done, in_cell_file = _stored_episodes(out, cell, fp, seeds)
        have = {r["seed"] for r in done}
        todo = [s for s in seeds if s not in have]
        if not todo:
            # all from a stored cell with more episodes: that file is kept as it is, for a
            # later rerun with as many again
            rows.append(_finish(out, cell, done, seed, noise, fp,
                                save=in_cell_file < len(done)))
            continue
        partial[cell.key] = done
        jobs += [Job(cell.key, cell.method, None, EpisodeSpec(
            cell.scenario, cell.agents, s, cell.neighbours, noise, safety=cell.safety))
            for s in todo]
    gif_agents: dict[str, int] = {}
    gif_prints: dict[str, str] = {}
    if gif and "giant" in methods and ("giant", False, neighbours_for["giant"]) in prints:
        for scenario, counts in paper()["grid"].items():
            agents = counts[len(counts) // 2]
            cell = Cell("giant", scenario, agents, neighbours_for["giant"])
            fp = cell_prints.get(cell.key) or digest(cell_fingerprint(
                prints["giant", False, cell.neighbours], cell, seed, noise))
            # a GIF is redrawn when the model, the rules or the layout changed, like a cell
            if _gif_print(out, scenario) != fp:
                gif_agents[scenario], gif_prints[scenario] = agents, fp
                jobs.append(Job(f"gif:{scenario}", "giant", None, EpisodeSpec(
                    scenario, agents, seed, neighbours_for["giant"], noise), record=True))

    def publish() -> list[dict]:
        ordered = sorted(rows, key=lambda r: order.get(Cell.of(r).key, len(order)))
        diffs = ablation_differences(ordered)     # once for both writers: it bootstraps
        write_table(out, ordered, skipped, diffs)
        write_comparison(out, ordered, skipped, diffs)
        return ordered

    problems = [f"{m}: {why}" for m, why in skipped.items()]
    ordered = publish()
    if not run:
        todo = {j.key for j in jobs if not j.key.startswith("gif:")}
        say(f"{len(rows)} of {len(cells)} cells done; {len(todo)} cells "
            f"({sum(not j.key.startswith('gif:') for j in jobs)} episodes) still to run; "
            "tables written from the stored cells only")
        return ordered, problems + [f"{k}: incomplete" for k in sorted(todo)]
    by_key = {c.key: c for c in cells}
    reused = len(rows)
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
            if len(done) < wanted[key]:
                write_json(partial_path(out, cell), {"seed": seed, "noise": noise,
                                                     "fingerprint": fp, "episodes": done})
                continue
            rows.append(_finish(out, cell, partial.pop(key), seed, noise, fp))
            bar.set_postfix_str(f"{key}: success {rows[-1]['success_rate']:.2f}")
            publish()
    problems += [f"{k}: incomplete" for k in partial]
    ordered = publish()
    bar_charts(out, ordered)
    wall_s = time.perf_counter() - t0
    # how long this run took, and on what: the table's time target is checked on this file
    write_json(out / "run.json", {"cells": len(cells), "cells_reused": reused,
                                  "episodes_run": len(jobs), "workers": workers,
                                  "wall_s": round(wall_s, 1), "complete": not partial,
                                  "provenance": stamp()})
    say(f"table of {len(rows)} cells; {len(jobs)} episodes run in {wall_s:.0f} s "
        f"-> {out / 'table.md'}")
    return ordered, problems


def _gif_print(out: Path, scenario: str) -> str | None:
    """The fingerprint a scenario's GIF was drawn under (None: no GIF, or one without)."""
    if not (out / f"{scenario}.gif").exists():
        return None
    try:
        return json.loads((out / f"{scenario}.gif.json").read_text()).get("fingerprint")
    except (FileNotFoundError, json.JSONDecodeError, AttributeError):
        return None


def _stored_episodes(out: Path, cell: Cell, fingerprint: str, seeds: range
                     ) -> tuple[list[dict], int]:
    """The episodes of ``seeds`` already run for ``cell`` under the same fingerprint, from
    its finished file (which may hold more seeds) and from its partial one, and how many of
    them came from the finished file."""
    found: dict[int, dict] = {}
    from_cell_file = 0
    for path, key in ((cell_path(out, cell), "episode_records"),
                      (partial_path(out, cell), "episodes")):
        try:
            d = json.loads(path.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            continue
        if not isinstance(d, dict) or d.get("fingerprint") != fingerprint:
            continue
        for r in d.get(key) or []:
            if isinstance(r, dict) and r.get("seed") in seeds and "records" in r \
                    and r["seed"] not in found:
                found[r["seed"]] = r
                from_cell_file += key == "episode_records"
    return [found[s] for s in sorted(found)], from_cell_file


def _finish(out: Path, cell: Cell, episodes: list[dict], seed: int, noise: str,
            fingerprint: str, save: bool = True) -> dict:
    """Score a complete cell and (``save``) store it and drop its partial file."""
    row = cell_row(cell.method, cell.scenario, cell.agents, cell.neighbours, noise, seed,
                   episodes, fingerprint, cell.safety)
    if save:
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

"""The development suite (``config/dev_suite.yaml``): what a training snapshot is scored on.

Why a suite of its own: a checkpoint chosen by its score on some episodes is no longer an
unbiased estimate on those episodes, so ``giant_train`` picks the shipped checkpoint and
draws its learning curve on DEVELOPMENT seeds only (``evaluation.splits``; refused
otherwise), never on the table's test split. The cells are the table's scenarios where the
policy alone is weakest plus layouts no training world uses (``config/scenarios/dev_*``),
so the choice rewards what the evaluation measures rather than what training already sees.
The policy runs alone (no safety layer), with ground-truth neighbours (the yaml says why).

The same format describes other development-split checks: ``config/generalisation.yaml``
(layouts nothing else uses, with a per-cell target) runs with ``giant_eval --suite``.

Selection score (``score``): overall success rate minus ``collision_weight`` x overall
collision rate, both over every robot of every cell pooled; the highest score wins, the
earlier snapshot on a tie.
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from giant_common.config import (
    FINITE_NON_NEGATIVE,
    Checked,
    ConfigError,
    choice,
    config_dir,
    fail,
    from_params,
    in_range,
    load_yaml,
    need,
    non_empty,
    param,
)
from giant_experiments.evaluation import splits
from giant_experiments.evaluation.harness import NOISE_MODES, EpisodeSpec
from giant_experiments.evaluation.methods import make_policy
from giant_experiments.evaluation.metrics import RobotRecord, aggregate
from giant_experiments.evaluation.runner import Job, cell_row, run_jobs
from giant_experiments.training.config import AT_LEAST_ONE
from giant_local_nav import variants

RATES = ("success_rate", "collision_rate", "stuck_rate")
SCORE_RULE = ("overall dev-suite success rate - {w:g} x overall collision rate (every robot "
              "of every cell pooled); the highest score is kept, the earlier one on a tie")


@dataclass
class DevCell(Checked):
    """One cell: ``episodes`` episodes of ``scenario`` with ``agents`` robots."""

    scenario: str = param(check=non_empty("doorway_eval"))
    agents: int = param(check=AT_LEAST_ONE)
    episodes: int = param(check=AT_LEAST_ONE)

    @property
    def key(self) -> str:
        """The cell's name in results and in the dev-curve CSV's columns."""
        return f"{self.scenario}_{self.agents}"


@dataclass
class DevSuite(Checked):
    """The suite; episode k of every cell uses seed ``seed + k``."""

    seed: int = param(splits.DEV_FIRST_SEED, check=in_range(0), note="the first episode seed")
    neighbours: str = param(variants.TRUTH, check=choice(*variants.EVAL_NEIGHBOUR_SOURCES))
    noise: str = param("paper", check=choice(*NOISE_MODES))
    workers: int = param(2, check=AT_LEAST_ONE)
    collision_weight: float = param(1.0, check=FINITE_NON_NEGATIVE)
    # Per-cell targets that ``giant_eval --suite`` checks (the defaults: none).
    success_min: float = param(0.0, check=in_range(0.0, 1.0),
                               note="a cell passes with success >= this")
    collision_max: float = param(1.0, check=in_range(0.0, 1.0),
                                 note="... and collisions <= this")
    cells: Any = field(default_factory=tuple)
    """tuple[DevCell, ...]: checked by ``dev_cells`` (a list of mappings, which the flat
    parameter coercion does not take)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.cells = dev_cells(self.cells)
        check_dev_seeds(self.seed, self.seeds())

    def seeds(self) -> range:
        """Every seed the suite runs."""
        return range(self.seed, self.seed + max(c.episodes for c in self.cells))

    @property
    def score_rule(self) -> str:
        return SCORE_RULE.format(w=self.collision_weight)


def dev_cells(value: Any) -> tuple[DevCell, ...]:
    """``cells``: a non-empty list of ``{scenario, agents, episodes}`` with known scenarios
    and distinct (scenario, agents)."""
    from giant_sim.scenarios import ScenarioError, scenario_names, scenario_path

    need(isinstance(value, list | tuple) and len(value) > 0, "cells",
         "a non-empty list of {scenario, agents, episodes}", value)
    out = []
    for i, c in enumerate(value):
        cell = c if isinstance(c, DevCell) else from_params(DevCell, c, f"cells[{i}]")
        try:
            scenario_path(cell.scenario)
        except ScenarioError:
            fail(f"cells[{i}].scenario", f"one of {scenario_names()} or a path to a scenario "
                 "YAML file", cell.scenario)
        out.append(cell)
    keys = [c.key for c in out]
    need(len(set(keys)) == len(keys), "cells", "cells with distinct (scenario, agents)", keys)
    return tuple(out)


def check_dev_seeds(seed: int, seeds: range) -> None:
    """ConfigError naming ``seed`` unless every seed is a development seed below the
    training layouts' (``splits``)."""
    last_first = splits.TRAIN_MIN_SEED - len(seeds)
    accepted = (f"in [{splits.DEV_FIRST_SEED}, {last_first}] (development seeds for its "
                f"{len(seeds)} episodes per cell")
    try:
        splits.refuse_tuning_on_test(seeds, "the dev suite (checkpoint selection)")
    except ValueError as e:
        fail("seed", f"{accepted}; {e})", seed)
    need(seeds[-1] < splits.TRAIN_MIN_SEED, "seed",
         f"{accepted}; seeds from {splits.TRAIN_MIN_SEED} on are training layouts)", seed)


def load_dev_suite(path: str | Path | None = None, check_layouts: bool = True) -> DevSuite:
    """Read ``config/dev_suite.yaml`` (or ``path``). ``check_layouts`` lays out each cell's
    first episode, so that a robot count a scenario cannot hold fails here, before training
    starts, not at the first snapshot."""
    from giant_sim.scenarios import ScenarioError, load_scenario

    p = Path(path) if path else config_dir() / "dev_suite.yaml"
    doc = load_yaml(p)
    suite = from_params(DevSuite, {} if doc is None else doc, str(p))
    if check_layouts:
        for i, c in enumerate(suite.cells):
            try:
                load_scenario(c.scenario, agents=c.agents, seed=suite.seed)
            except ScenarioError as e:
                raise ConfigError(f"{p}: cells[{i}] ({c.scenario}, agents {c.agents}) cannot "
                                  f"be laid out: {e}") from None
    return suite


def score(overall: dict[str, float], suite: DevSuite) -> float:
    """The selection score of ``overall`` rates (``SCORE_RULE``)."""
    return float(overall["success_rate"] - suite.collision_weight * overall["collision_rate"])


def meets_target(rates: dict[str, float], suite: DevSuite) -> bool:
    """A cell's ``rates`` meet the suite's target: success >= ``success_min`` and
    collisions <= ``collision_max``."""
    return bool(rates["success_rate"] >= suite.success_min
                and rates["collision_rate"] <= suite.collision_max)


def evaluate(model_path: str | Path, variant: str, suite: DevSuite) -> dict[str, Any]:
    """Run the suite on the ONNX model ``model_path`` of training variant ``variant`` (the
    policy alone): ``evaluate_method`` for the variant's evaluation method."""
    return evaluate_method(variants.variant(variant).method, model_path, suite)


def evaluate_method(method: str, model_path: str | Path | None, suite: DevSuite,
                    safety: bool = False) -> dict[str, Any]:
    """Run the suite for evaluation method ``method`` (``model_path``: its ONNX model, None
    for the shipped one or a method without one), alone or behind the safety layer.
    Returns per cell the success / collision / stuck rates with their 95 % bootstrap
    intervals over episodes (``runner.cell_row``), the overall rates over every robot, the
    selection ``score`` and the evaluation's wall and CPU seconds. Raises ValueError for a
    non-development seed, RuntimeError for a failed episode."""
    splits.refuse_tuning_on_test(suite.seeds(), "dev_suite.evaluate")
    make_policy(method, model_path, safety=safety)   # fail fast: a missing or wrong model
    model = None if model_path is None else str(model_path)
    jobs = [Job(c.key, method, model,
                EpisodeSpec(c.scenario, c.agents, suite.seed + k, suite.neighbours, suite.noise,
                            safety=safety))
            for c in suite.cells for k in range(c.episodes)]
    t0 = time.perf_counter()
    by_cell: dict[str, list[dict]] = defaultdict(list)
    for r in run_jobs(jobs, suite.workers):
        if "error" in r:
            raise RuntimeError(f"dev suite {r['key']} seed {r['seed']} failed: {r['error']}")
        by_cell[r["key"]].append(r)
    wall = time.perf_counter() - t0
    cells = []
    for c in suite.cells:
        row = cell_row(method, c.scenario, c.agents, suite.neighbours, suite.noise, suite.seed,
                       by_cell[c.key], safety=safety)
        cells.append({"key": c.key, "scenario": c.scenario, "agents": c.agents,
                      "episodes": row["episodes"], "robots": row["robots"],
                      "collisions_with": row["collisions_with"],
                      **{k: row[k] for k in RATES}, **{k + "_ci95": row[k + "_ci95"]
                                                      for k in RATES}})
    pooled = aggregate([RobotRecord(**d) for rs in by_cell.values() for r in rs
                        for d in r["records"]])
    overall = {"robots": pooled["robots"], **{k: pooled[k] for k in RATES}}
    for c in cells:
        c["meets_target"] = meets_target(c, suite)
    return {"method": method, "model": model, "safety": safety,
            "target": {"success_min": suite.success_min, "collision_max": suite.collision_max},
            "seeds": [suite.seeds()[0], suite.seeds()[-1]], "neighbours": suite.neighbours,
            "noise": suite.noise, "cells": cells, "overall": overall,
            "score": score(overall, suite), "score_rule": suite.score_rule,
            "wall_s": round(wall, 1),
            "cpu_s": round(sum(r.get("cpu_s", 0.0) for rs in by_cell.values() for r in rs), 1)}

"""The workspace's architecture as tests: the layers of the import graph, a runtime without
torch, and one table of variants that every list of methods, model files and inputs derives
from (``giant_local_nav.variants``)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"

LAYERS = {"giant_common": 0, "giant_sim": 1, "giant_planner": 1, "giant_tracker": 1,
          "giant_local_nav": 2, "giant_experiments": 3, "giant_bringup": 4}
"""giant_common < {sim, planner, tracker} < local_nav < experiments < bringup; a package may
import its own layer's only if it is itself (sim, planner and tracker are independent)."""
RUNTIME = ("giant_common", "giant_sim", "giant_planner", "giant_tracker", "giant_local_nav")


# --------------------------------------------------------------------------- import graph


def modules(src: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every Python module of every package under ``src``."""
    out = {}
    for pkg in sorted(p for p in src.iterdir() if (p / p.name).is_dir()):
        for f in sorted((pkg / pkg.name).rglob("*.py")):
            parts = list(f.relative_to(pkg).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def imports(name: str, path: Path, known: dict[str, Path]) -> list[tuple[str, int]]:
    """(imported module, line) of every import in the module, lazy ones inside functions
    included (they are dependencies too) and ``if TYPE_CHECKING:`` blocks excluded (they
    never run). ``from pkg import sub`` depends on ``pkg.sub`` when that is a module."""
    tree = ast.parse(path.read_text(), str(path))
    typing_only = {id(n) for node in ast.walk(tree)
                   if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
                   for n in ast.walk(node)}
    out = []
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                module = ".".join(base + ([module] if module else []))
            for a in node.names:
                sub = f"{module}.{a.name}"
                out.append((sub if sub in known else module, node.lineno))
    return out


def layer_violations(src: Path) -> list[str]:
    """Every import of a higher layer, or of a sibling package of the same layer."""
    known = modules(src)
    problems = []
    for name, path in known.items():
        own = name.split(".")[0]
        for target, line in imports(name, path, known):
            top = target.split(".")[0]
            if top in LAYERS and own in LAYERS and top != own and LAYERS[top] >= LAYERS[own]:
                problems.append(f"{path.relative_to(src)}:{line}: {own} (layer "
                                f"{LAYERS[own]}) imports {target} (layer {LAYERS[top]})")
    return problems


def import_cycles(src: Path) -> list[list[str]]:
    """The strongly connected components (more than one module) of the module graph."""
    known = modules(src)
    graph = {n: sorted({t for t, _ in imports(n, p, known) if t in known and t != n})
             for n, p in known.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:           # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph) + 100))
    for v in graph:
        if v not in index:
            visit(v)
    return cycles


def test_no_import_from_a_lower_layer_to_a_higher_one():
    assert len(modules(SRC)) > 100
    assert layer_violations(SRC) == []


def test_no_import_cycles_between_modules():
    assert import_cycles(SRC) == []


def _package(src: Path, name: str, files: dict[str, str]) -> None:
    for rel, text in {"__init__.py": "", **files}.items():
        f = src / name / name / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(textwrap.dedent(text))


def test_the_checks_find_planted_violations_and_cycles(tmp_path):
    _package(tmp_path, "giant_common", {"a.py": "from giant_local_nav import b\n",
                                        "ok.py": "from typing import TYPE_CHECKING\n"
                                                 "if TYPE_CHECKING:\n"
                                                 "    import giant_bringup\n"})
    _package(tmp_path, "giant_sim", {"s.py": "def f():\n    import giant_planner.p\n"})
    _package(tmp_path, "giant_planner", {"p.py": "import giant_common.ok\n"})
    _package(tmp_path, "giant_local_nav", {"b.py": "from . import c\n",
                                           "c.py": "from giant_local_nav.b import x\n"})
    problems = layer_violations(tmp_path)
    assert len(problems) == 2
    assert "giant_common (layer 0) imports giant_local_nav.b (layer 2)" in problems[0]
    assert "giant_sim (layer 1) imports giant_planner.p (layer 1)" in problems[1]
    assert import_cycles(tmp_path) == [["giant_local_nav.b", "giant_local_nav.c"]]


_NO_TORCH = """
import importlib, importlib.abc, json, sys

class NoTorch(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ImportError(f"no torch on a robot: {name}")
        return None

sys.meta_path.insert(0, NoTorch())
failed = {}
for name in json.loads(sys.stdin.read()):
    try:
        importlib.import_module(name)
    except Exception as e:
        failed[name] = f"{type(e).__name__}: {e}"
print(json.dumps({"failed": failed, "torch": sorted(m for m in sys.modules
                                                   if m.split(".")[0] == "torch")}))
"""


def test_runtime_packages_import_without_torch():
    """A robot runs sim/planner/tracker/local_nav (node modules included) without the
    training stack: every module imports while ``import torch`` fails."""
    names = [n for n in modules(SRC) if n.split(".")[0] in RUNTIME]
    assert {"giant_local_nav.node", "giant_tracker.node", "giant_planner.node",
            "giant_sim.node", "giant_common.config"} <= set(names)
    r = subprocess.run([sys.executable, "-c", _NO_TORCH], input=json.dumps(names),
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out == {"failed": {}, "torch": []}


# --------------------------------------------------------------------------- the variant table


def test_the_table_is_consistent():
    from giant_local_nav import variants as v

    assert v.VARIANTS == ("giant", "no_gp", "no_gnn", "drl_nav")
    assert v.GIANT_VARIANTS == ("giant", "no_gp", "no_gnn")
    for field in ("key", "method", "model_file"):
        values = [getattr(row, field) for row in v.TABLE]
        assert len(set(values)) == len(values), field
    assert all(row.model_file.endswith(".onnx") for row in v.TABLE)
    assert [row.uses_neighbours for row in v.TABLE] == [True, True, False, False]
    with pytest.raises(ValueError, match=r"variant must be one of \['giant', 'no_gp', "
                                         r"'no_gnn'\], got 'drl_nav'"):
        v.check_variant("drl_nav")
    with pytest.raises(ValueError, match=r"neighbour_source must be one of \['tracker', "
                                         r"'none'\], got 'tracked_clusters'"):
        v.check_neighbour_source("tracked_clusters", v.NODE_NEIGHBOUR_SOURCES)


def test_evaluation_methods_are_the_tables_plus_the_baselines():
    from giant_experiments.baselines import BASELINES
    from giant_experiments.evaluation.methods import DEFAULT_NEIGHBOURS, METHODS, make_policy
    from giant_experiments.evaluation.table import TABLE_METHODS
    from giant_local_nav.variants import EVAL_NEIGHBOUR_SOURCES, TABLE

    assert len(set(METHODS)) == len(METHODS)
    assert set(METHODS) == {row.method for row in TABLE} | set(BASELINES)
    assert set(TABLE_METHODS) <= set(METHODS)
    assert set(DEFAULT_NEIGHBOURS) == set(METHODS)
    assert set(DEFAULT_NEIGHBOURS.values()) <= set(EVAL_NEIGHBOUR_SOURCES)
    with pytest.raises(ValueError, match="accepted: .*'giant-no-gp'.*'nh-orca'"):
        make_policy("giant_no_gp")


def test_training_and_models_use_the_table():
    from giant_experiments.baselines.drl_nav import MODEL_FILE, VARIANT, DrlNavLayout
    from giant_experiments.training.config import DRL_NAV, TRAIN_VARIANTS
    from giant_local_nav.models import shipped_model
    from giant_local_nav.observation import ObservationConfig, input_names
    from giant_local_nav.variants import BY_KEY, GIANT_VARIANTS, TABLE, VARIANTS

    assert TRAIN_VARIANTS == VARIANTS and DRL_NAV == VARIANT == "drl_nav"
    assert BY_KEY[VARIANT].model_file == MODEL_FILE
    cfg = ObservationConfig.default()
    for key in GIANT_VARIANTS:
        assert input_names(key) == BY_KEY[key].inputs
        assert tuple(cfg.input_shapes(key)) == BY_KEY[key].inputs
    assert tuple(DrlNavLayout.default().input_shapes()) == BY_KEY[VARIANT].inputs
    for row in TABLE:                      # a shipped model has the table's file and inputs
        try:
            path = shipped_model(row.key)
        except RuntimeError:               # ModelError: not trained yet on this checkout
            continue
        assert path.name == row.model_file
        import onnxruntime as ort

        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        assert tuple(i.name for i in session.get_inputs()) == row.inputs


def test_every_tool_takes_its_neighbour_sources_from_the_one_vocabulary():
    from giant_bringup.stack.config import NEIGHBOURS, load_config
    from giant_experiments.evaluation.harness import NEIGHBOUR_SOURCES, EpisodeSpec
    from giant_local_nav.params import local_nav_params
    from giant_local_nav.variants import (
        EVAL_NEIGHBOUR_SOURCES,
        GIANT_VARIANTS,
        NODE_NEIGHBOUR_SOURCES,
    )
    from giant_local_nav.variants import NEIGHBOUR_SOURCES as ALL

    assert set(NODE_NEIGHBOUR_SOURCES) | set(EVAL_NEIGHBOUR_SOURCES) == set(ALL)
    assert NEIGHBOURS == NODE_NEIGHBOUR_SOURCES and NEIGHBOUR_SOURCES == EVAL_NEIGHBOUR_SOURCES
    lp = local_nav_params()
    assert lp.neighbour_source in NODE_NEIGHBOUR_SOURCES and lp.variant in GIANT_VARIANTS
    with pytest.raises(ValueError, match=r"neighbours.*\['tracker', 'none'\]"):
        load_config(overrides={"neighbours": "truth"})
    with pytest.raises(ValueError, match=r"variant.*\['giant', 'no_gp', 'no_gnn'\]"):
        load_config(overrides={"variant": "drl_nav"})
    with pytest.raises(ValueError, match=r"\['tracker', 'truth'\]"):
        EpisodeSpec("circle_eval", neighbours="none")


def test_no_variant_method_or_model_file_is_spelled_outside_the_table():
    """Names are written once: any other module takes them from ``variants`` (docstrings
    may mention them). ``giant`` itself is too common a word to search for."""
    from giant_local_nav.variants import TABLE

    words = set()
    for row in TABLE:
        words |= {row.key, row.method, row.model_file, Path(row.model_file).stem}
    words.discard("giant")
    found = []
    for path in sorted(SRC.rglob("*.py")):
        if path.name == "variants.py" and path.parent.name == "giant_local_nav":
            continue
        tree = ast.parse(path.read_text(), str(path))
        docs = {id(n.value) for n in ast.walk(tree)
                if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)}
        found += [f"{path.relative_to(SRC)}:{n.lineno}: {n.value!r}" for n in ast.walk(tree)
                  if isinstance(n, ast.Constant) and n.value in words and id(n) not in docs]
    assert found == []

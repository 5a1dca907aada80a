"""giant_bringup's parts in layers: ``faults`` (fault injection, soak) never imports
``bench`` (the giant_bench sections that run it); what both need -- the DDS probe and its
latency scoring -- lives below both."""

from __future__ import annotations

import ast
from pathlib import Path

import giant_bringup

PKG = Path(giant_bringup.__file__).parent


def imported(path: Path) -> set[str]:
    """Every module a file imports, at module level or inside functions."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def test_faults_and_the_shared_probe_never_import_bench() -> None:
    files = [*sorted((PKG / "faults").glob("*.py")), PKG / "probe.py", PKG / "latency.py"]
    assert len(files) > 3
    for f in files:
        bench = sorted(m for m in imported(f) if m.startswith("giant_bringup.bench"))
        assert not bench, f"{f.relative_to(PKG)} imports {bench}"
    for f in (PKG / "probe.py", PKG / "latency.py"):
        above = sorted(m for m in imported(f) if m.startswith(("giant_bringup.faults",
                                                               "giant_bringup.stack")))
        assert not above, f"{f.name} imports {above}"
    uses = {f.name for f in (PKG / "bench" / "e2e.py", PKG / "faults" / "soak.py")
            if "giant_bringup.probe" in imported(f)}
    assert uses == {"e2e.py", "soak.py"}

"""No import cycles in mrsim, netmodels or descriptors, and the packages' one-way rule.

The graph is read from the source (``ast``), not by importing: every ``import`` statement counts,
the lazy ones inside functions too, since a cycle of lazy imports is still two modules that
each need the other. ``from pkg import name`` is an edge to the module ``pkg.name`` when there
is one, else to ``pkg`` itself (its ``__init__``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("mrsim", "netmodels", "descriptors")


def module_files(packages=PACKAGES, root: Path = ROOT) -> dict[str, Path]:
    """Module name -> file, for every ``.py`` file of the packages."""
    out = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _resolve(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph(files: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the modules of ``files`` it imports (anywhere in its body)."""
    graph: dict[str, set[str]] = {m: set() for m in files}
    for module, path in files.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(module, node, path.name == "__init__.py")
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base
                           for a in node.names]
            for target in targets:
                while target and target not in files:  # `import a.b.c` of a non-module attr
                    target = target.rpartition(".")[0]
                if target and target != module:
                    graph[module].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


@pytest.fixture(scope="module")
def graph():
    return import_graph(module_files())


def test_the_walker_finds_a_cycle_of_lazy_imports(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from pkg.b import g\n")
    (pkg / "b.py").write_text("from . import c\n")
    (pkg / "c.py").write_text("import pkg.a\n")
    (pkg / "d.py").write_text("from pkg import a, e\n")
    (pkg / "e.py").write_text("")
    g = import_graph(module_files(("pkg",), tmp_path))
    assert g["pkg.d"] == {"pkg.a", "pkg.e"}
    assert cycles(g) == [["pkg.a", "pkg.b", "pkg.c"]]


# Cycles that existed when this test was written, each with what breaks it. Remove an entry
# when its cycle is gone (the second test below insists); never add one.
KNOWN_CYCLES: set[tuple[str, ...]] = set()


def test_no_new_import_cycles(graph):
    found = [c for c in cycles(graph) if tuple(c) not in KNOWN_CYCLES]
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_known_cycles_are_still_there(graph):
    """A known cycle that was broken leaves the list (so it cannot come back unnoticed)."""
    gone = KNOWN_CYCLES - {tuple(c) for c in cycles(graph)}
    assert not gone, f"no longer cycles, remove from KNOWN_CYCLES: {sorted(gone)}"


def test_netmodels_and_descriptors_never_import_mrsim_or_each_other(graph):
    for module, targets in graph.items():
        top = module.split(".")[0]
        if top == "mrsim":
            continue
        foreign = {t for t in targets if t.split(".")[0] != top}
        assert not foreign, f"{module} imports {sorted(foreign)}"


def test_the_run_pipeline_points_one_way(graph):
    """The runner calls the evaluation; the evaluation and the results know nothing of it."""
    assert "mrsim.runner" not in graph["mrsim.evaluate"]
    results_imports = graph["mrsim.results"] - {"mrsim.errors"}
    assert not results_imports, f"mrsim.results must stay neutral: {sorted(results_imports)}"

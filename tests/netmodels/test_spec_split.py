"""The spec grammar apart from the spec model (issue 14): every spec string parses to the same
``LinkSpec`` as before the split (a golden file written by the parser before it), the same errors,
the public names where they were, and no import cycle inside netmodels."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

import netmodels
from netmodels import NetmodelsError, parse_link, presets
from netmodels.spec import (  # the names netmodels.spec has always offered
    MIN_MTU_BYTES,
    ArqConfig,
    BernoulliLoss,
    ContactWindow,
    GilbertElliottLoss,
    LinkSpec,
    Outage,
)

GOLDEN = json.loads((Path(__file__).parent / "data" / "spec_golden.json").read_text())
PACKAGE = Path(netmodels.__file__).parent


@pytest.mark.parametrize("text", sorted(GOLDEN["good"]))
def test_every_spec_string_parses_to_the_same_linkspec(text):
    spec = parse_link(text)
    assert [repr(spec), str(spec)] == GOLDEN["good"][text]
    assert parse_link(str(spec)) == spec


@pytest.mark.parametrize("text", sorted(GOLDEN["bad"]))
def test_every_bad_spec_string_gives_the_same_error(text):
    with pytest.raises(NetmodelsError) as err:
        parse_link(text)
    assert str(err.value) == GOLDEN["bad"][text]


def test_presets_resolve_to_the_same_specs():
    assert {n: repr(presets.get(n)) for n in presets.names()} == GOLDEN["presets"]


def test_the_model_and_the_names_are_where_they_were():
    assert MIN_MTU_BYTES == 68 and ContactWindow(0.0, 1.0).end_s == 1.0
    for cls in (ArqConfig, BernoulliLoss, GilbertElliottLoss, LinkSpec, Outage):
        assert getattr(netmodels, cls.__name__, cls) is cls
    assert netmodels.parse_link is parse_link


def _imports(path: Path) -> set[str]:
    """The netmodels modules ``path`` imports anywhere (lazy imports count)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and not node.level:
            base = node.module
            out.update(f"{base}.{a.name}" if (PACKAGE / f"{a.name}.py").exists()
                       and base == "netmodels" else base for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m == "netmodels" or m.startswith("netmodels.")}


def test_no_import_cycles_in_netmodels_and_the_grammar_needs_no_registry():
    graph = {f"netmodels.{p.stem}": _imports(p) - {f"netmodels.{p.stem}"}
             for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            if n == "netmodels":
                raise AssertionError(f"{m} imports the package front netmodels/__init__")
            assert state.get(n) != 1, f"import cycle: {' -> '.join(path + [n])}"
            if n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert "netmodels.presets" not in graph["netmodels.grammar"]
    assert "netmodels.grammar" not in graph["netmodels.linkspec"]
    assert not any(m.startswith("mrsim") for p in PACKAGE.glob("*.py")
                   for m in _imports_any(p))


def _imports_any(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def test_the_grammar_refuses_plugin_specs_that_the_front_hands_on():
    from netmodels import grammar

    with pytest.raises(NetmodelsError, match="link-model plugin"):
        grammar.parse_link("plugin:toy")
    with pytest.raises(NetmodelsError, match="toy"):  # the front asks the plugins (none here)
        parse_link("plugin:toy")

"""Imports flow one way: no cycles between rearrange's modules; no submodule hidden by a name."""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import networkx as nx
import pytest

import rearrange

SRC = Path(rearrange.__file__).parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, *, lazy: bool) -> set[str]:
    """The rearrange modules ``path`` imports: at module level (outside ``TYPE_CHECKING``), and
    inside functions too when ``lazy``."""
    tree = ast.parse(path.read_text())
    found: set[str] = set()

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.ImportFrom) and child.module and (lazy or not in_function):
                if child.module.startswith("rearrange"):
                    found.add(child.module)
                    found.update(f"{child.module}.{a.name}" for a in child.names)
            elif isinstance(child, ast.Import) and (lazy or not in_function):
                found.update(a.name for a in child.names if a.name.startswith("rearrange"))
            visit(child, inner)

    visit(tree, False)
    return found


def _graph(lazy: bool) -> nx.DiGraph:
    files = {_module_name(p): p for p in SRC.rglob("*.py")}
    g = nx.DiGraph()
    g.add_nodes_from(files)
    for name, path in files.items():
        for target in _imports(path, lazy=lazy):
            if target in files and target != name:
                g.add_edge(name, target)
    # A package's __init__ is imported by every submodule import; that is not a dependency.
    g.remove_edges_from([(a, b) for a, b in g.edges if a.startswith(b + ".")])
    return g


@pytest.mark.parametrize("lazy", [False, True], ids=["module level", "with lazy imports"])
def test_no_import_cycles(lazy: bool) -> None:
    g = _graph(lazy)
    cycles = list(nx.simple_cycles(g))
    assert not cycles, cycles[:5]


def test_core_does_not_import_planners_plotting_or_cli() -> None:
    g = _graph(lazy=False)
    core = ("rearrange.geometry", "rearrange.scene", "rearrange.plans", "rearrange.simulate",
            "rearrange.validation", "rearrange.metrics", "rearrange.formats")
    for mod in core:
        reach = nx.descendants(g, mod)
        bad = [m for m in reach if m.startswith(("rearrange.planners", "rearrange.plotting",
                                                  "rearrange.cli", "rearrange.api"))]
        assert not bad, (mod, bad)


def test_no_submodule_is_shadowed_by_a_package_attribute() -> None:
    # e.g. rearrange.plan (the function) must not hide a module rearrange/plan.py.
    for info in pkgutil.iter_modules(rearrange.__path__):
        if info.name in vars(rearrange):
            attr = getattr(rearrange, info.name)
            assert attr is importlib.import_module(f"rearrange.{info.name}"), info.name

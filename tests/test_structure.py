"""Imports go one way, on every module of harness/, planners/ and hw/, lazy imports included.

The layers: ``harness.core`` <- ``planners`` <- ``harness.bench`` <- ``harness.sweep`` <- the
command line (``harness.cli``), and ``harness.core`` <- ``harness.sim`` <- ``harness.bench``;
``hw`` builds on ``harness.core`` and ``harness.sim`` only. Every ``import`` statement counts,
at module level, inside a function, or under ``if TYPE_CHECKING:``. The rules are read from the
source with :mod:`ast`, so a module need not be importable for its imports to be judged.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

from tests.conftest import ROOT

PACKAGES = ("harness", "planners", "hw")

#: Which layers each layer may import (itself included).
ALLOWED: dict[str, frozenset[str]] = {
    "core": frozenset({"core"}),
    "planners": frozenset({"core", "planners"}),
    "sim": frozenset({"core", "sim"}),
    "bench": frozenset({"core", "planners", "sim", "bench"}),
    "sweep": frozenset({"core", "planners", "sim", "bench", "sweep"}),
    "cli": frozenset({"core", "planners", "sim", "bench", "sweep", "cli"}),
    "hw": frozenset({"core", "sim", "hw"}),
}

#: Libraries the core must not load: it is the light, testable model under everything.
CORE_FORBIDS = ("mujoco", "matplotlib", "dask", "distributed", "ompl", "mealpy", "serial")


@dataclass(frozen=True)
class Import:
    """One imported module, as written in one importing module."""

    importer: str
    target: str
    line: int

    def where(self) -> str:
        return f"{self.importer} (line {self.line}) imports {self.target}"


def layer(module: str) -> str:
    """The layer a first-party module belongs to."""
    parts = module.split(".")
    if parts[0] == "planners":
        return "planners"
    if parts[0] == "hw":
        return "hw"
    if len(parts) > 1 and parts[1] in ("core", "sim", "bench", "sweep"):
        return parts[1]
    return "cli"  # harness itself, harness.cli, harness.__main__


@cache
def modules() -> dict[str, Path]:
    """Every first-party module by dotted name."""
    found: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _resolve(importer: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    is_package = modules()[importer].name == "__init__.py"
    base = importer.split(".")[: len(importer.split(".")) - node.level + is_package]
    return ".".join(base + ([node.module] if node.module else []))


@cache
def imports() -> tuple[Import, ...]:
    """Every first-party import of every module; ``from P import m`` counts as module P.m."""
    known = modules()
    found: list[Import] = []
    for name, path in known.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, node)
                # A submodule is imported as itself; a private name as base._name, so that
                # the private rule sees it; any other name as its module.
                targets = [
                    f"{base}.{a.name}"
                    if f"{base}.{a.name}" in known or a.name.startswith("_")
                    else base
                    for a in node.names
                ]
            else:
                continue
            found += [Import(name, t, node.lineno) for t in targets if t.split(".")[0] in PACKAGES]
    return tuple(dict.fromkeys(found))


def third_party_imports(module: str) -> set[str]:
    tree = ast.parse(modules()[module].read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    return names


def is_command_line(module: str) -> bool:
    """A module that parses a command line: a ``__main__``, or a ``main`` run under a guard.

    (``python -m hw.build`` builds with no arguments to parse: a library with a guard.)
    """
    if module.endswith("__main__") or module == "harness.cli":
        return True
    text = modules()[module].read_text(encoding="utf-8")
    return 'if __name__ == "__main__"' in text and "\ndef main(" in text


def test_the_scan_sees_every_layer_and_lazy_imports() -> None:
    # The rules below are only as good as the scan: it must find the layers and the imports
    # made inside functions (the command line imports most of what it runs lazily).
    assert {layer(m) for m in modules()} == set(ALLOWED)
    lazy = [i for i in imports() if i.importer == "harness.cli" and i.target.startswith("harness.")]
    assert any(layer(i.target) == "sweep" for i in lazy)


def test_each_layer_imports_only_the_layers_below_it() -> None:
    bad = [
        f"{i.where()}: a {layer(i.importer)} module may import only "
        f"{', '.join(sorted(ALLOWED[layer(i.importer)]))}"
        for i in imports()
        if layer(i.target) not in ALLOWED[layer(i.importer)]
    ]
    assert not bad, "\n".join(bad)


def _private(target: str) -> str | None:
    """The package a private module or name belongs to, or None if ``target`` is public."""
    parts = target.split(".")
    for k, part in enumerate(parts):
        if part.startswith("_") and not part.startswith("__"):
            return ".".join(parts[:k])
    return None


def test_nothing_reaches_into_another_packages_private_modules() -> None:
    bad = []
    for i in imports():
        owner = _private(i.target)
        if owner is not None and not (i.importer + ".").startswith(owner + "."):
            bad.append(f"{i.where()}: private to {owner}")
    assert not bad, "\n".join(bad)


def test_outside_planners_only_the_package_and_its_families_are_imported() -> None:
    # planners.X (a family package or a top-level module) is public; planners.grid.shortest
    # is reached through planners.grid, so a family can move its modules about freely.
    bad = [
        f"{i.where()}: import it from {'.'.join(i.target.split('.')[:2])}"
        for i in imports()
        if layer(i.importer) != "planners"
        and i.target.startswith("planners.")
        and len(i.target.split(".")) > 2
    ]
    assert not bad, "\n".join(bad)


def test_no_command_line_module_imports_another() -> None:
    bad = [
        i.where()
        for i in imports()
        if i.target in modules()
        and is_command_line(i.importer)
        and is_command_line(i.target)
        and i.target != i.importer
        # python -m harness runs harness/__main__.py, a shim over harness.cli.
        and not (i.importer == "harness.__main__" and i.target == "harness.cli")
    ]
    assert not bad, "\n".join(bad)


def _cycles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    graph: dict[str, set[str]] = {m: set() for m in modules()}
    for i in imports():
        if i.target in graph and i.target != i.importer:
            graph[i.importer].add(i.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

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
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_module_imports_itself_back_through_others() -> None:
    assert _cycles() == []


def test_the_cycle_finder_finds_a_cycle(monkeypatch: pytest.MonkeyPatch) -> None:
    # Feed the finder a made-up back edge: core.geometry importing core.scenario, which
    # imports core.geometry, must come out as one component.
    fake = (*imports(), Import("harness.core.geometry", "harness.core.scenario", 1))
    monkeypatch.setattr(sys.modules[__name__], "imports", lambda: fake)
    assert any({"harness.core.geometry", "harness.core.scenario"} <= set(c) for c in _cycles())


@pytest.mark.parametrize("module", sorted(m for m in modules() if layer(m) == "core"))
def test_a_core_module_loads_no_simulator_plotting_or_planner_library(module: str) -> None:
    assert not (third_party_imports(module) & set(CORE_FORBIDS))


def test_loading_a_scenario_builds_no_planner() -> None:
    code = (
        "import sys\nfrom harness.core.scenario_file import load_scenario\n"
        "sc = load_scenario('scenarios/case1.toml')\n"
        "print(type(sc.planners['bezier']).__name__, 'planners' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert done.stdout.split() == ["PlannerSpec", "False"]

"""The registry: one line per kind, each kind's module found and imported only when asked for."""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys

import pytest

import planners
from planners import Planner, known_kinds, planner_class
from planners.registry import KINDS
from tests.conftest import ROOT


def _planner_modules() -> dict[str, str]:
    """Every public module of the package that defines a ``PLANNER``, by that planner's kind."""
    found: dict[str, str] = {}
    for info in pkgutil.walk_packages(planners.__path__, prefix="planners."):
        if info.ispkg or any(p.startswith("_") for p in info.name.split(".")[1:]):
            continue
        cls = getattr(importlib.import_module(info.name), "PLANNER", None)
        if isinstance(cls, type) and issubclass(cls, Planner):
            assert cls.kind not in found, f"{cls.kind} defined by {found[cls.kind]} and {info.name}"
            found[cls.kind] = info.name
    return found


def test_the_table_names_every_planner_module_and_nothing_else() -> None:
    assert _planner_modules() == KINDS


def test_a_kind_gives_its_class_and_an_unknown_kind_lists_the_known_ones() -> None:
    assert planner_class("nurbs").kind == "nurbs"
    assert known_kinds() == sorted(KINDS)
    with pytest.raises(KeyError, match=r"known kinds: astar, astar_joint, bezier, .*shortest"):
        planner_class("rrt-connect-ultra")


def test_a_curve_plan_imports_no_compiler_ompl_optimiser_or_dask() -> None:
    code = (
        "import sys\n"
        "from harness.core.scenario_file import load_scenario\n"
        "from planners import build_planner\n"
        "sc = load_scenario('scenarios/case1.toml')\n"
        "build_planner(sc, 'bezier').plan(sc)\n"
        "heavy = ('numba', 'ompl', 'mealpy', 'dask', 'distributed', 'mujoco', 'matplotlib')\n"
        "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in heavy)))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == ""


FAMILIES = ("planners.curves", "planners.grid", "planners.optimised", "planners.sampling")


def test_the_family_packages_load_nothing_heavy_until_a_name_is_used() -> None:
    code = (
        "import sys\n"
        + "".join(f"import {family}\n" for family in FAMILIES)
        + "heavy = ('numba', 'ompl', 'mealpy', 'opytimizer', 'dask', 'scipy')\n"
        "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in heavy)))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == ""


@pytest.mark.parametrize("family", FAMILIES)
def test_a_family_package_gives_each_public_name_of_its_modules(family: str) -> None:
    package = importlib.import_module(family)
    for name in package.__all__:
        value = getattr(package, name)
        homes = [
            m
            for m in sys.modules.values()
            if getattr(m, "__name__", "").startswith(f"{family}.") and vars(m).get(name) is value
        ]
        assert homes, f"{family}.{name} is no name of a module of the family"
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        _ = package.nothing

"""Planner kinds and where each is defined; a kind's module is imported only when asked for."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from functools import cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from planners.budget import (
    DEFAULT_BUDGET_S,
    MAX_BUDGET_CHECKS,
    MAX_BUDGET_ITERATIONS,
    MAX_BUDGET_S,
    MAX_SEEDS,
    RANDOMISED_SEEDS,
    Budget,
)
from planners.interface import Planner, PlannerFields

if TYPE_CHECKING:
    from harness.core.scenario import Scenario

FloatArray = NDArray[np.float64]


#: Every planner kind and the module that defines it (its ``PLANNER``). A new planner is one
#: module and one line here; ``tests/planners/test_registry.py`` checks the table against the
#: package's modules.
KINDS: dict[str, str] = {
    "line": "planners.curves.line",
    "bezier": "planners.curves.bezier",
    "nurbs": "planners.curves.nurbs",
    "bezier_opt": "planners.optimised.bezier_opt",
    "nurbs_opt": "planners.optimised.nurbs_opt",
    "astar": "planners.grid.astar",
    "astar_joint": "planners.grid.astar_joint",
    "theta_star": "planners.grid.theta_star",
    "shortest": "planners.grid.shortest",
    "ompl": "planners.sampling.ompl_planner",
}


@cache
def _load(kind: str) -> type[Planner]:
    module = importlib.import_module(KINDS[kind])
    cls = getattr(module, "PLANNER", None)
    if not (isinstance(cls, type) and issubclass(cls, Planner)) or cls.kind != kind:
        raise RuntimeError(f"{KINDS[kind]}.PLANNER is not a Planner of kind {kind!r}")
    return cls


def lazy_exports(package: str, exports: Mapping[str, str]) -> Callable[[str], object]:
    """A family package's module ``__getattr__``: its public names, each imported from its
    module when first asked for, so that importing the family loads no planner's
    dependencies (numba, OMPL, mealpy, scipy) until one is used.

    Args:
        package: the package's ``__name__``, for messages.
        exports: each public name and the module that defines it.
    """

    def getattr_(name: str) -> object:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(exports[name]), name)

    return getattr_


def known_kinds() -> list[str]:
    """The planner kinds available, sorted."""
    return sorted(KINDS)


def planner_class(kind: str) -> type[Planner]:
    """The planner class for ``kind``.

    Raises:
        KeyError: unknown kind; the message lists the known ones.
    """
    if kind not in KINDS:
        raise KeyError(f"unknown planner kind; known kinds: {', '.join(known_kinds())}")
    return _load(kind)


def build_planner(scenario: Scenario, name: str) -> Planner:
    """Build the planner of the scenario's ``[planners.NAME]`` table.

    The registry reads ``kind`` and the options common to every planner: ``budget_s`` (the
    wall-clock budget [s], in (0, :data:`MAX_BUDGET_S`], default :data:`DEFAULT_BUDGET_S`),
    ``budget_checks`` and ``budget_iterations`` (work budgets, from 1 to
    :data:`MAX_BUDGET_CHECKS` / :data:`MAX_BUDGET_ITERATIONS`, default none; read only for
    a planner whose ``work_units`` name them, unknown keys elsewhere) and ``seeds`` (1 to
    :data:`MAX_SEEDS`; default 1, or 20 for a randomised planner); the planner class reads
    the rest, and any key nobody read is an error.

    Raises:
        ScenarioError: no such planner, an unknown kind, or a bad field, naming the file,
            the field and the value.
    """
    fields = PlannerFields(scenario, name)
    kind = fields.string("kind", name)
    try:
        cls = planner_class(kind)
    except KeyError as e:
        fields.fail("kind", str(e.args[0]), kind)
    time_s = fields.number("budget_s", DEFAULT_BUDGET_S, positive=True, maximum=MAX_BUDGET_S)
    # A planner without a work budget does not read its fields: they are unknown keys there.
    checks = iterations = None
    if "checks" in cls.work_units:
        checks = fields.optional_integer("budget_checks", minimum=1, maximum=MAX_BUDGET_CHECKS)
    if "iterations" in cls.work_units:
        iterations = fields.optional_integer(
            "budget_iterations", minimum=1, maximum=MAX_BUDGET_ITERATIONS
        )
    default_seeds = 1 if cls.deterministic else RANDOMISED_SEEDS
    seeds = fields.integer("seeds", default_seeds, minimum=1, maximum=MAX_SEEDS)
    planner = cls.from_fields(name, fields)
    fields.finish()
    budget = Budget(time_s, checks, iterations)
    accepted = planner.accepted_work_units()
    for unit in budget.work:
        if unit not in accepted:
            known = ", ".join(f"budget_{u}" for u in accepted) or "none: only budget_s"
            fields.fail(
                f"budget_{unit}",
                f"this {kind} planner cannot stop on {unit}; its work budgets: {known}",
                getattr(budget, unit),
            )
    planner.budget, planner.seeds = budget, seeds
    return planner


def build_planners(scenario: Scenario) -> dict[str, Planner]:
    """Build every planner of the scenario, in file order (checks every planner table).

    Raises:
        ScenarioError: the first bad planner table, naming the file, the field and the value.
    """
    return {name: build_planner(scenario, name) for name in scenario.planners}

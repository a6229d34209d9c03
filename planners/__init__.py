"""Path planners behind one interface, found by ``kind``: one module per planner.

A planner module (in a family subpackage: ``curves/``, ``grid/``, ``sampling/``,
``optimised/``) defines a subclass of :class:`Planner` with a class attribute ``kind``, exposes
it as ``PLANNER`` and has one line in :data:`planners.registry.KINDS`. The scenario keeps each
``[planners.NAME]`` table as data; :func:`build_planner` imports the one module its kind names
and builds the planner, so a Bezier plan loads no OMPL, numba or mealpy.

This package re-exports the interface (:mod:`~planners.interface`), the errors
(:mod:`~planners.errors`), budgets (:mod:`~planners.budget`), path types
(:mod:`~planners.path`), the path check (:mod:`~planners.check`), the registry
(:mod:`~planners.registry`) and the planner families (:mod:`~planners.family`).
"""

from __future__ import annotations

from planners.budget import (
    DEFAULT_BUDGET_S,
    MAX_BUDGET_CHECKS,
    MAX_BUDGET_ITERATIONS,
    MAX_BUDGET_S,
    MAX_SEEDS,
    WORK_UNITS,
    Budget,
    BudgetTracker,
)
from planners.check import check_path
from planners.errors import BUDGET_KINDS, NO_PATH_REASONS, NoPath, PathRejected, PlanningError
from planners.family import (
    FAMILIES,
    FAMILY_KEYS,
    OTHER_FAMILY,
    Family,
    canonical_member,
    family_index,
    family_label,
    planner_family,
)
from planners.interface import Found, Planner, PlannerFields
from planners.path import PathCheck, PlanResult, PlanStats, SampledPath, Solution
from planners.registry import build_planner, build_planners, known_kinds, planner_class

__all__ = [
    "BUDGET_KINDS",
    "DEFAULT_BUDGET_S",
    "FAMILIES",
    "FAMILY_KEYS",
    "MAX_BUDGET_CHECKS",
    "MAX_BUDGET_ITERATIONS",
    "MAX_BUDGET_S",
    "MAX_SEEDS",
    "NO_PATH_REASONS",
    "OTHER_FAMILY",
    "WORK_UNITS",
    "Budget",
    "BudgetTracker",
    "Family",
    "Found",
    "NoPath",
    "PathCheck",
    "PathRejected",
    "PlanResult",
    "PlanStats",
    "Planner",
    "PlannerFields",
    "PlanningError",
    "SampledPath",
    "Solution",
    "build_planner",
    "build_planners",
    "canonical_member",
    "check_path",
    "family_index",
    "family_label",
    "known_kinds",
    "planner_class",
    "planner_family",
]

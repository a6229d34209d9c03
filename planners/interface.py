"""The planner interface: one configured planner, built from its scenario table."""

from __future__ import annotations

import dataclasses
import time
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from harness.core.fields import Fields
from planners.budget import RANDOMISED_SEEDS, Budget, BudgetTracker
from planners.check import check_path
from planners.path import PlanResult, PlanStats, SampledPath, Solution

if TYPE_CHECKING:
    from typing import Self

    from harness.core.scenario import Scenario

FloatArray = NDArray[np.float64]


class Planner(ABC):
    """A configured planner: its inputs come from a ``[planners.NAME]`` table of a scenario.

    Subclasses set ``kind`` (and ``deterministic = False`` when a seed changes the result),
    parse their inputs in :meth:`from_fields`, and implement either :meth:`solve` (the entry
    point: scenario, budget, seed -> path and statistics) or, for a curve that needs neither a
    budget nor a seed, :meth:`generate`, which the default :meth:`solve` times. A planner never
    reads files or draws.

    A planner that honours a work budget lists its units in ``work_units`` (a subset of
    :data:`WORK_UNITS`) and judges it with :meth:`track_budget`; the table's
    ``budget_checks`` / ``budget_iterations`` are refused for a planner that does not.

    Attributes:
        name: the planner's name in the scenario.
        budget: the run's limits from the table's ``budget_s``, ``budget_checks`` and
            ``budget_iterations``.
        seeds: how many seeds the benchmark table runs, from the table's ``seeds``.
    """

    kind: ClassVar[str]
    deterministic: ClassVar[bool] = True
    work_units: ClassVar[tuple[str, ...]] = ()

    def __init__(self, name: str) -> None:
        self.name = name
        self.budget = Budget()
        self.seeds = 1 if self.deterministic else RANDOMISED_SEEDS

    @property
    def budget_s(self) -> float:
        """The wall-clock budget of :attr:`budget` [s]."""
        return self.budget.time_s

    @budget_s.setter
    def budget_s(self, value: float) -> None:
        self.budget = dataclasses.replace(self.budget, time_s=value)

    def accepted_work_units(self) -> tuple[str, ...]:
        """The work units this configured planner can stop on (``work_units`` by default)."""
        return type(self).work_units

    def track_budget(self, budget_s: float) -> BudgetTracker:
        """Start judging one run: :attr:`budget`'s work limits, ``budget_s`` [s] of wall clock.

        Call it when the run starts (the clock starts here), then
        ``tracker.check(checks=..., iterations=...)`` with the run's counters wherever the
        run can stop, and at its end.
        """
        return BudgetTracker(self.name, dataclasses.replace(self.budget, time_s=budget_s))

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.solve is Planner.solve and cls.generate is Planner.generate:
            raise TypeError(f"planner class {cls.__name__} must implement solve() or generate()")

    @classmethod
    @abstractmethod
    def from_fields(cls, name: str, fields: Fields) -> Self:
        """Build the planner from its scenario table; errors name the file and the field."""

    @abstractmethod
    def inputs(self) -> dict[str, Any]:
        """The planner's inputs as plain JSON-able data, for result metadata."""

    def solve(self, scenario: Scenario, *, budget_s: float, seed: int) -> Solution:
        """Plan a path from the scenario's start to its goal.

        The default runs :meth:`generate` once and times it; budget and seed are unused.

        Args:
            scenario: the problem.
            budget_s: wall-clock budget [s], > 0.
            seed: random seed (ignored by deterministic planners).

        Returns:
            The unchecked path and the run's statistics.

        Raises:
            NoPath: no path within the budget, with the reason.
        """
        t0 = time.perf_counter()
        path = self.generate(scenario)
        return Solution(path, PlanStats(time.perf_counter() - t0, deterministic=True))

    def generate(self, scenario: Scenario) -> SampledPath:
        """The path alone: :meth:`solve` under the planner's own budget and seed 0."""
        return self.solve(scenario, budget_s=self.budget_s, seed=0).path

    def plan(self, scenario: Scenario, *, seed: int = 0) -> PlanResult:
        """Solve under the planner's own budget and check the path.

        Raises:
            NoPath: the planner found no path.
            PathRejected: the path leaves the acceptable area.
            PlanningError: the path misses the start or goal.
        """
        sol = self.solve(scenario, budget_s=self.budget_s, seed=seed)
        check = check_path(scenario, self.name, sol.path)
        return PlanResult(self.name, self.kind, sol.path, check, sol.stats)


class PlannerFields(Fields):
    """The :class:`Fields` of one ``[planners.NAME]`` table, with the scenario it belongs to.

    Options whose bounds follow from the scenario (a grid spacing, from the workspace size)
    read ``scenario``; a table read without one (a planner built from defaults) is bounded
    by the default workspace.

    Attributes:
        scenario: the scenario whose table this is.
    """

    def __init__(self, scenario: Scenario, name: str) -> None:
        super().__init__(
            scenario.planner(name).table, file=scenario.source, path=f"planners.{name}"
        )
        self.scenario = scenario

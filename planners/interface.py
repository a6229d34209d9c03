"""The planner interface: one configured planner, built from its scenario table."""

from __future__ import annotations

import dataclasses
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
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


@dataclass(frozen=True)
class Found:
    """What a budgeted :meth:`Planner.search` found: how to sample its path, and its counts.

    Attributes:
        sample: makes the sampled path; :meth:`Planner.solve` calls it once the clock has
            stopped, so sampling the output is not planning time.
        checks: pose validity checks the run performed, its final count for the work
            budget (the unit of :attr:`PlanStats.collision_checks`) [checks].
        iterations: main-loop iterations, the final count for the work budget.
        states: vertices or states in the planner's graph or tree.
        history: (time [s], best length so far [cm]) pairs, for anytime planners.
        extra: planner-specific figures by name, units in the name.
    """

    sample: Callable[[], SampledPath]
    checks: int
    iterations: int
    states: int = 0
    history: tuple[tuple[float, float], ...] = ()
    extra: Mapping[str, float] = field(default_factory=dict)


class Planner(ABC):
    """A configured planner: its inputs come from a ``[planners.NAME]`` table of a scenario.

    Subclasses set ``kind`` (and ``deterministic = False`` when a seed changes the result),
    parse their inputs in :meth:`from_fields`, and implement one of:

    - :meth:`search`, for a planner with a budget: :meth:`solve` starts the clock, hands it
      the run's :class:`BudgetTracker`, judges the counts it returns and times it;
    - :meth:`generate`, for a curve that needs neither a budget nor a seed, which
      :meth:`solve` times;
    - :meth:`solve` itself, for a planner that times its own run (OMPL's).

    A planner never reads files or draws. A planner that honours a work budget lists its
    units in ``work_units`` (a subset of :data:`WORK_UNITS`); the table's
    ``budget_checks`` / ``budget_iterations`` are refused for a planner that does not.
    :meth:`inputs` reports the attributes named in ``input_names`` unless overridden.

    Attributes:
        name: the planner's name in the scenario.
        budget: the run's limits from the table's ``budget_s``, ``budget_checks`` and
            ``budget_iterations``.
        seeds: how many seeds the benchmark table runs, from the table's ``seeds``.
    """

    kind: ClassVar[str]
    deterministic: ClassVar[bool] = True
    work_units: ClassVar[tuple[str, ...]] = ()
    input_names: ClassVar[tuple[str, ...]] = ()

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

        The clock starts here; :meth:`solve` calls it for a planner with a :meth:`search`.
        A planner with a :meth:`solve` of its own calls it when its run starts, then
        ``tracker.check(checks=..., iterations=...)`` with the run's counters wherever the
        run can stop, and at its end.

        Raises:
            ValueError: ``budget_s`` is not in (0, :data:`MAX_BUDGET_S`].
        """
        return BudgetTracker(self.name, dataclasses.replace(self.budget, time_s=budget_s))

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        hooks = ("solve", "search", "generate")
        if all(getattr(cls, h) is getattr(Planner, h) for h in hooks):
            raise TypeError(
                f"planner class {cls.__name__} must implement search(), generate() or solve()"
            )

    @classmethod
    @abstractmethod
    def from_fields(cls, name: str, fields: Fields) -> Self:
        """Build the planner from its scenario table; errors name the file and the field."""

    def inputs(self) -> dict[str, Any]:
        """The planner's inputs as plain JSON-able data, for result metadata.

        By default the attributes named in ``input_names``, in that order.
        """
        return {name: getattr(self, name) for name in self.input_names}

    def solve(self, scenario: Scenario, *, budget_s: float, seed: int) -> Solution:
        """Plan a path from the scenario's start to its goal.

        For a planner with a :meth:`search`, the one place its budget is kept: the clock
        starts, :meth:`search` runs with the tracker, its final counts are judged, the clock
        stops and the path is sampled. For a curve, :meth:`generate` runs once and is timed;
        budget and seed are unused.

        Args:
            scenario: the problem.
            budget_s: wall-clock budget [s], in (0, :data:`MAX_BUDGET_S`].
            seed: random seed (ignored by deterministic planners).

        Returns:
            The unchecked path and the run's statistics.

        Raises:
            NoPath: no path within the budget, with the reason; reason ``"budget"`` with
                ``budget_kind`` "work" when the final counts overrun the work budget, else
                "time" when the run outlasted ``budget_s``.
        """
        if type(self).search is Planner.search:
            t0 = time.perf_counter()
            path = self.generate(scenario)
            return Solution(path, PlanStats(time.perf_counter() - t0, deterministic=True))
        tracker = self.track_budget(budget_s)
        found = self.search(scenario, tracker, seed=seed)
        tracker.check(checks=found.checks, iterations=found.iterations)
        elapsed = tracker.elapsed_s()
        stats = PlanStats(
            time_s=elapsed,
            iterations=found.iterations,
            states=found.states,
            collision_checks=found.checks,
            deterministic=self.deterministic,
            history=found.history,
            extra=found.extra,
        )
        return Solution(found.sample(), stats)

    def search(self, scenario: Scenario, tracker: BudgetTracker, *, seed: int) -> Found:
        """Run the planner under ``tracker``'s budget (see :meth:`solve`).

        Call ``tracker.check(checks=..., iterations=...)`` wherever the run can stop early;
        :meth:`solve` judges the counts returned.

        Args:
            scenario: the problem.
            tracker: the run's budget and clock.
            seed: random seed (ignored by deterministic planners).

        Raises:
            NoPath: no path, with the reason (``"budget"`` from the tracker).
        """
        raise NotImplementedError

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

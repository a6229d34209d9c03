"""A run's limits, in seconds and in work units, and the tracker that judges them."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NoReturn

from planners.errors import NoPath

DEFAULT_BUDGET_S = 1.0


#: Longest wall-clock budget a planner table may ask for: an hour [s].
MAX_BUDGET_S = 3600.0


#: Largest work budgets a planner table may ask for: a billion pose checks (hours of the
#: slowest checker) and a hundred million iterations of a planner's main loop.
MAX_BUDGET_CHECKS = 1_000_000_000


MAX_BUDGET_ITERATIONS = 100_000_000


#: Most seeds one planner table may run.
MAX_SEEDS = 10_000


RANDOMISED_SEEDS = 20


#: The work units a budget can count: pose validity checks, main-loop iterations.
WORK_UNITS = ("checks", "iterations")


@dataclass(frozen=True)
class Budget:
    """What one planning run may spend; the run ends on whichever limit comes first.

    The work limits count what the planner computes, not how fast the machine computes it:
    a deterministic planner (or a randomised one with a fixed seed) stopped by a work limit
    gives the same result on an idle and on a loaded machine. The wall clock stays as a
    backstop.

    Attributes:
        time_s: wall-clock budget [s], in (0, :data:`MAX_BUDGET_S`].
        checks: pose validity checks the run may perform (the unit of
            :attr:`PlanStats.collision_checks`) [checks], or None for no such limit.
        iterations: iterations of the planner's main loop (expansions, optimiser steps or
            epochs; the unit of :attr:`PlanStats.iterations`), or None for no such limit.
    """

    time_s: float = DEFAULT_BUDGET_S
    checks: int | None = None
    iterations: int | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_s) and 0.0 < self.time_s <= MAX_BUDGET_S):
            raise ValueError(
                f"time_s must be a number of seconds in (0, {MAX_BUDGET_S:g}] (got {self.time_s!r})"
            )
        for name, most in (("checks", MAX_BUDGET_CHECKS), ("iterations", MAX_BUDGET_ITERATIONS)):
            v = getattr(self, name)
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= most
            ):
                raise ValueError(
                    f"{name} must be None or a whole number in [1, {most:,}] (got {v!r})"
                )

    @property
    def work(self) -> tuple[str, ...]:
        """The work units this budget limits, a subset of :data:`WORK_UNITS`."""
        return tuple(u for u in WORK_UNITS if getattr(self, u) is not None)

    def describe(self) -> str:
        """The limits in words, e.g. ``"20,000 checks or 30 s"``."""
        parts = [f"{getattr(self, u):,} {u}" for u in self.work]
        return " or ".join([*parts, f"{self.time_s:g} s"])


class BudgetTracker:
    """The clock and the work limits of one planning run: the one place a budget is judged.

    :meth:`Planner.solve` makes one when a run starts (:meth:`Planner.track_budget`), hands
    it to the planner's :meth:`Planner.search`, which calls :meth:`check` with its counters
    wherever it can stop (after each expansion, round or phase), and judges the final counts
    itself; since the counts of a deterministic run do not depend on the load, that final
    judgement alone makes the work budget exact.

    Attributes:
        planner: the planner's name, for the NoPath.
        budget: the run's limits.
        t0: when the run started (``time.perf_counter()``) [s].
    """

    def __init__(self, planner: str, budget: Budget) -> None:
        self.planner = planner
        self.budget = budget
        self.t0 = time.perf_counter()

    def elapsed_s(self) -> float:
        """Wall-clock time since the run started [s]."""
        return time.perf_counter() - self.t0

    def time_left_s(self) -> float:
        """Wall-clock budget left [s]; <= 0 when spent."""
        return self.budget.time_s - self.elapsed_s()

    def checks_left(self, used: int) -> int | None:
        """Checks left after ``used`` of them (may be <= 0), or None without a check limit."""
        return None if self.budget.checks is None else self.budget.checks - used

    def iterations_left(self, used: int) -> int | None:
        """Iterations left after ``used``, or None without an iteration limit."""
        return None if self.budget.iterations is None else self.budget.iterations - used

    def out_of_work(self, *, checks: int = 0, iterations: int = 0) -> bool:
        """Whether a work limit is used up (nothing left to start another round on).

        Unlike :meth:`spent`, reaching a limit counts: a run with no work left cannot start
        another round, while one that used exactly its budget has not overrun it.

        Args:
            checks: pose validity checks performed so far [checks].
            iterations: main-loop iterations so far.
        """
        left = (self.checks_left(checks), self.iterations_left(iterations))
        return any(n is not None and n <= 0 for n in left)

    def spent(self, *, checks: int = 0, iterations: int = 0) -> str:
        """Which budget the counts so far overrun: "work", else "time", else "".

        Work is judged first, so that a run over both always says "work", whatever the load.

        Args:
            checks: pose validity checks performed so far [checks].
            iterations: main-loop iterations so far.
        """
        b = self.budget
        if (b.checks is not None and checks > b.checks) or (
            b.iterations is not None and iterations > b.iterations
        ):
            return "work"
        return "time" if self.elapsed_s() > b.time_s else ""

    def check(self, *, checks: int = 0, iterations: int = 0) -> None:
        """End the run with a budget NoPath if :meth:`spent` says a budget is overrun.

        Raises:
            NoPath: reason ``"budget"`` with ``budget_kind`` "work" or "time".
        """
        kind = self.spent(checks=checks, iterations=iterations)
        if kind:
            self.fail(kind, checks=checks, iterations=iterations)

    def fail(self, kind: str, *, checks: int = 0, iterations: int = 0, why: str = "") -> NoReturn:
        """Raise the budget NoPath of ``kind`` ("time" or "work"), with the counts in words.

        Raises:
            NoPath: always.
        """
        b = self.budget
        if kind == "work":
            used = [f"{checks:,} checks of {b.checks:,}"] if b.checks is not None else []
            if b.iterations is not None:
                used.append(f"{iterations:,} iterations of {b.iterations:,}")
            detail = ", ".join(used)
        else:
            detail = f"took {self.elapsed_s():.3g} s of {b.time_s:g} s"
        detail = f"{why}; {detail}" if why else detail
        raise NoPath(self.planner, "budget", detail, budget_kind=kind)

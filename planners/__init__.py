"""Path planners behind one interface, found by ``kind``: one module per planner.

A planner module (here or in a family subpackage: ``curves/``, ``grid/``, ``sampling/``,
``optimised/``) defines a subclass of :class:`Planner` with a class attribute ``kind`` and
exposes it as ``PLANNER``. The scenario keeps each ``[planners.NAME]`` table as data;
:func:`build_planner` builds the planner from it, so the harness core imports no planner.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import pkgutil
import time
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import TYPE_CHECKING, Any, ClassVar, NoReturn

import numpy as np
from numpy.typing import NDArray

from harness.collision import clearance
from harness.errors import HarnessError
from harness.fields import Fields
from harness.kinematics import forward_kinematics
from harness.workspace import PointClass, classify_points

if TYPE_CHECKING:
    from typing import Self

    from harness.scenario import Scenario

__all__ = [
    "BUDGET_KINDS",
    "DEFAULT_BUDGET_S",
    "MAX_BUDGET_CHECKS",
    "MAX_BUDGET_ITERATIONS",
    "MAX_BUDGET_S",
    "MAX_SEEDS",
    "NO_PATH_REASONS",
    "WORK_UNITS",
    "Budget",
    "BudgetTracker",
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
    "check_path",
    "known_kinds",
    "planner_class",
]

FloatArray = NDArray[np.float64]
ENDPOINT_TOLERANCE_CM = 1e-6
FK_TOLERANCE_CM = 1e-6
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
NO_PATH_REASONS = (
    "budget",
    "start_enclosed",
    "goal_enclosed",
    "disconnected",
    "clearance",
    "unresolved",
)
#: Which budget ended a run that spent one: the wall clock, or a count of work.
BUDGET_KINDS = ("time", "work")
#: The work units a budget can count: pose validity checks, main-loop iterations.
WORK_UNITS = ("checks", "iterations")


class PlanningError(HarnessError):
    """A planner could not produce an acceptable path."""


class NoPath(PlanningError):
    """A planner found no path within its budget, and says why.

    Attributes:
        planner: the planner's name in the scenario.
        reason: one of :data:`NO_PATH_REASONS`: ``"budget"`` (budget spent),
            ``"start_enclosed"`` / ``"goal_enclosed"`` (no free neighbour around it),
            ``"disconnected"`` (start and goal lie in different parts of the free space;
            the reference says it only with a proof), ``"clearance"`` (the required
            clearance margin leaves no room), ``"unresolved"`` (no path found at the
            finest resolution tried, and no proof that none exists).
        detail: one human sentence, or "".
        budget_kind: for reason ``"budget"``, which budget ended the run: ``"time"`` (the
            wall clock, ``budget_s``) or ``"work"`` (a count of checks or iterations, which
            does not depend on the machine's load); "" for every other reason. A budget
            NoPath raised without a kind is a wall-clock one.
    """

    def __init__(
        self, planner: str, reason: str, detail: str = "", *, budget_kind: str = ""
    ) -> None:
        if reason not in NO_PATH_REASONS:
            raise ValueError(f"reason must be one of {', '.join(NO_PATH_REASONS)} (got {reason!r})")
        if reason == "budget":
            budget_kind = budget_kind or "time"
            if budget_kind not in BUDGET_KINDS:
                raise ValueError(
                    f"budget_kind must be one of {', '.join(BUDGET_KINDS)} (got {budget_kind!r})"
                )
        elif budget_kind:
            raise ValueError(f"only reason 'budget' has a budget_kind (got {budget_kind!r})")
        self.planner = planner
        self.reason = reason
        self.detail = detail
        self.budget_kind = budget_kind
        label = f"{budget_kind} budget spent" if budget_kind else ""
        tail = ": ".join(part for part in (label, detail) if part)
        tail = f" ({tail})" if tail else ""
        super().__init__(f"planner {planner!r}: no path: {reason}{tail}")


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

    A planner makes one with :meth:`Planner.track_budget` when its run starts and calls
    :meth:`check` with its counters wherever it can stop (after each expansion, round or
    phase); with only the counts at the end, one call there makes the work budget exact
    all the same, since the counts of a deterministic run do not depend on the load.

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


class PathRejected(PlanningError):
    """The path leaves the acceptable area: the paper's planner 'shuts down'.

    Attributes:
        sample: index of the first offending sample.
        point: its tip position (x, y) [cm].
        reason: its :class:`PointClass`.
        obstacle: 0-based index of the obstacle touched, or -1.
    """

    def __init__(
        self, planner: str, sample: int, point: FloatArray, reason: PointClass, obstacle: int
    ) -> None:
        self.sample = sample
        self.point = (float(point[0]), float(point[1]))
        self.reason = reason
        self.obstacle = obstacle
        super().__init__(
            f"planner {planner!r}: sample {sample} at ({self.point[0]:.3f}, {self.point[1]:.3f})"
            f" cm leaves the acceptable area: {reason.describe(obstacle)}"
        )


@dataclass(frozen=True)
class SampledPath:
    """A planned path, before it is checked.

    Attributes:
        u: path parameter of each sample, shape (N,) (planner-specific units).
        xy: tip positions, shape (N, 2) [cm].
        q: joint angles, shape (N, 2) [rad], for planners that plan in joint space (then
            ``xy`` is their forward kinematics and checks and the time law use ``q``); None
            for tip-space planners, whose poses are the scenario's IK branch of ``xy``.
    """

    u: FloatArray
    xy: FloatArray
    q: FloatArray | None = None

    def __post_init__(self) -> None:
        n = len(self.xy)
        if np.shape(self.xy) != (n, 2) or np.shape(self.u) != (n,):
            raise ValueError(
                f"a sampled path needs u of shape (N,) and xy of shape (N, 2) "
                f"(got {np.shape(self.u)} and {np.shape(self.xy)})"
            )
        if self.q is not None and np.shape(self.q) != (n, 2):
            raise ValueError(f"q must have shape ({n}, 2) like xy (got {np.shape(self.q)})")


@dataclass(frozen=True)
class PlanStats:
    """What one planning run cost.

    Attributes:
        time_s: wall-clock planning time [s].
        iterations: iterations of the planner's main loop (expansions, optimiser steps).
        states: vertices or states in the planner's graph or tree.
        collision_checks: pose validity checks performed.
        deterministic: whether the same inputs always give the same path.
        history: (time [s], best length so far [cm]) pairs, for anytime planners.
        extra: planner-specific figures by name (e.g. ``simplification_time_s``,
            ``joint_length_rad``); units in the name.
    """

    time_s: float
    iterations: int = 0
    states: int = 0
    collision_checks: int = 0
    deterministic: bool = True
    history: tuple[tuple[float, float], ...] = ()
    extra: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Solution:
    """What :meth:`Planner.solve` returns: the path and its run statistics.

    Attributes:
        path: the sampled path, unchecked.
        stats: the run's statistics.
    """

    path: SampledPath
    stats: PlanStats


@dataclass(frozen=True)
class PathCheck:
    """The validation of a path against the workspace analysis.

    Attributes:
        q: joint angles of each sample, shape (N, 2) [rad]: the path's own ``q`` when it has
            one, else the arm's IK branch of its tip positions.
        min_clearance_cm: smallest clearance of either link to any obstacle [cm]
            (``inf`` without obstacles).
        clearance_by_obstacle_cm: smallest clearance to each obstacle, shape (M,) [cm].
    """

    q: FloatArray
    min_clearance_cm: float
    clearance_by_obstacle_cm: FloatArray


@dataclass(frozen=True)
class PlanResult:
    """A checked path, ready to become a trajectory.

    Attributes:
        planner: the planner's name in the scenario.
        kind: the planner's kind (module).
        path: the sampled path.
        check: its validation, with the joint angles.
        stats: the planning run's statistics.
    """

    planner: str
    kind: str
    path: SampledPath
    check: PathCheck
    stats: PlanStats = field(default_factory=lambda: PlanStats(0.0))


def _check_endpoints(scenario: Scenario, planner: str, xy: FloatArray) -> None:
    for label, idx, target in (("start", 0, scenario.start), ("goal", -1, scenario.goal)):
        gap = float(np.hypot(*(xy[idx] - np.asarray(target))))
        if gap > ENDPOINT_TOLERANCE_CM:
            raise PlanningError(
                f"planner {planner!r}: the path's {'first' if idx == 0 else 'last'} sample "
                f"({xy[idx][0]:.4f}, {xy[idx][1]:.4f}) cm misses the scenario's {label} "
                f"{tuple(target)} by {gap:.4g} cm"
            )


def _check_joint_path(scenario: Scenario, planner: str, path: SampledPath) -> PathCheck:
    arm, q = scenario.arm, np.asarray(path.q, dtype=float)
    _, tip = forward_kinematics(arm, q)
    off = np.hypot(*(tip - path.xy).T)
    if off.size and float(off.max()) > FK_TOLERANCE_CM:
        i = int(np.argmax(off))
        raise PlanningError(
            f"planner {planner!r}: sample {i}'s tip ({path.xy[i][0]:.4f}, {path.xy[i][1]:.4f}) "
            f"cm is not the forward kinematics of its joint angles (off by {off[i]:.3g} cm)"
        )
    outside = np.flatnonzero(~arm.within_limits(q))
    if outside.size:
        i = int(outside[0])
        raise PathRejected(planner, i, path.xy[i], PointClass.JOINT_LIMITS, -1)
    m = len(scenario.obstacles)
    if not m:
        return PathCheck(q=q, min_clearance_cm=math.inf, clearance_by_obstacle_cm=np.zeros(0))
    c = clearance(arm, scenario.obstacles, q)
    worst = np.argmin(c, axis=1)
    hit = np.flatnonzero(c[np.arange(len(q)), worst] <= 0.0)
    if hit.size:
        i = int(hit[0])
        raise PathRejected(planner, i, path.xy[i], PointClass.COLLISION, int(worst[i]))
    return PathCheck(q=q, min_clearance_cm=float(c.min()), clearance_by_obstacle_cm=c.min(axis=0))


def check_path(scenario: Scenario, planner: str, path: SampledPath) -> PathCheck:
    """Check every sample of a path the way the workspace analysis classifies a point.

    The path must start at the scenario's start and end at its goal, and each sample must be
    acceptable: reachable on the arm's IK branch (or, for a path with joint angles ``q``, the
    forward kinematics of ``q``), inside the joint limits, and with both links clear of every
    obstacle.

    Raises:
        PathRejected: naming the first offending sample and, for a collision, the obstacle.
        PlanningError: the path does not start at the start or end at the goal.
    """
    xy = path.xy
    _check_endpoints(scenario, planner, xy)
    if path.q is not None:
        return _check_joint_path(scenario, planner, path)
    found = classify_points(scenario, xy)
    bad = np.flatnonzero(found.classes != PointClass.ACCEPTABLE)
    if bad.size:
        i = int(bad[0])
        raise PathRejected(
            planner, i, xy[i], PointClass(int(found.classes[i])), int(found.obstacle[i])
        )
    m = found.clearance.shape[1]
    return PathCheck(
        q=found.q,
        min_clearance_cm=float(found.min_clearance.min()),
        clearance_by_obstacle_cm=found.clearance.min(axis=0) if m else np.zeros(0),
    )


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


def _family_modules() -> list[str]:
    """Dotted names of every planner module here and in subpackages, skipping ``_`` names."""
    names = []
    for info in pkgutil.walk_packages(__path__, prefix=f"{__name__}."):
        if any(part.startswith("_") for part in info.name.split(".")[1:]):
            continue
        if not info.ispkg:
            names.append(info.name)
    return sorted(names)


@cache
def _registry() -> dict[str, type[Planner]]:
    found: dict[str, type[Planner]] = {}
    for name in _family_modules():
        module = importlib.import_module(name)
        cls = getattr(module, "PLANNER", None)
        if isinstance(cls, type) and issubclass(cls, Planner):
            if cls.kind in found:
                raise RuntimeError(
                    f"planner kind {cls.kind!r} is defined twice: by {found[cls.kind].__module__}"
                    f" and {cls.__module__}"
                )
            found[cls.kind] = cls
    return found


def known_kinds() -> list[str]:
    """The planner kinds available, sorted."""
    return sorted(_registry())


def planner_class(kind: str) -> type[Planner]:
    """The planner class for ``kind``.

    Raises:
        KeyError: unknown kind; the message lists the known ones.
    """
    try:
        return _registry()[kind]
    except KeyError:
        raise KeyError(f"unknown planner kind; known kinds: {', '.join(known_kinds())}") from None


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

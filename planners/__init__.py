"""Path planners behind one interface, found by ``kind``: one module per planner.

A planner module (here or in a family subpackage: ``curves/``, ``grid/``, ``sampling/``,
``optimised/``) defines a subclass of :class:`Planner` with a class attribute ``kind`` and
exposes it as ``PLANNER``. The scenario keeps each ``[planners.NAME]`` table as data;
:func:`build_planner` builds the planner from it, so the harness core imports no planner.
"""

from __future__ import annotations

import importlib
import math
import pkgutil
import time
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import TYPE_CHECKING, Any, ClassVar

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
    "DEFAULT_BUDGET_S",
    "NO_PATH_REASONS",
    "NoPath",
    "PathCheck",
    "PathRejected",
    "PlanResult",
    "PlanStats",
    "Planner",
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
RANDOMISED_SEEDS = 20
NO_PATH_REASONS = (
    "budget",
    "start_enclosed",
    "goal_enclosed",
    "disconnected",
    "clearance",
    "unresolved",
)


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
    """

    def __init__(self, planner: str, reason: str, detail: str = "") -> None:
        if reason not in NO_PATH_REASONS:
            raise ValueError(f"reason must be one of {', '.join(NO_PATH_REASONS)} (got {reason!r})")
        self.planner = planner
        self.reason = reason
        self.detail = detail
        tail = f" ({detail})" if detail else ""
        super().__init__(f"planner {planner!r}: no path: {reason}{tail}")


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

    Attributes:
        name: the planner's name in the scenario.
        budget_s: the planning time budget from the table's ``budget_s`` [s].
        seeds: how many seeds the benchmark table runs, from the table's ``seeds``.
    """

    kind: ClassVar[str]
    deterministic: ClassVar[bool] = True

    def __init__(self, name: str) -> None:
        self.name = name
        self.budget_s = DEFAULT_BUDGET_S
        self.seeds = 1 if self.deterministic else RANDOMISED_SEEDS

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

    The registry reads ``kind`` and the options common to every planner, ``budget_s`` (> 0,
    default :data:`DEFAULT_BUDGET_S`) and ``seeds`` (>= 1; default 1, or 20 for a randomised
    planner); the planner class reads the rest, and any key nobody read is an error.

    Raises:
        ScenarioError: no such planner, an unknown kind, or a bad field, naming the file,
            the field and the value.
    """
    spec = scenario.planner(name)
    fields = Fields(spec.table, file=scenario.source, path=f"planners.{name}")
    kind = fields.string("kind", name)
    try:
        cls = planner_class(kind)
    except KeyError as e:
        fields.fail("kind", str(e.args[0]), kind)
    budget = fields.number("budget_s", DEFAULT_BUDGET_S, positive=True)
    default_seeds = 1 if cls.deterministic else RANDOMISED_SEEDS
    seeds = fields.integer("seeds", default_seeds, minimum=1)
    planner = cls.from_fields(name, fields)
    fields.finish()
    planner.budget_s, planner.seeds = budget, seeds
    return planner


def build_planners(scenario: Scenario) -> dict[str, Planner]:
    """Build every planner of the scenario, in file order (checks every planner table).

    Raises:
        ScenarioError: the first bad planner table, naming the file, the field and the value.
    """
    return {name: build_planner(scenario, name) for name in scenario.planners}

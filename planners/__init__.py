"""Path planners behind one interface, found by name: one module in this package per planner.

A planner module defines a subclass of :class:`Planner` with a class attribute ``kind`` and
exposes it as ``PLANNER``. :func:`planner_class` finds it by that ``kind``.
"""

from __future__ import annotations

import importlib
import pkgutil
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from harness.errors import HarnessError
from harness.workspace import PointClass, classify_points

if TYPE_CHECKING:
    from typing import Self

    from harness.fields import Fields
    from harness.scenario import Scenario

__all__ = [
    "PathCheck",
    "PathRejected",
    "PlanResult",
    "Planner",
    "PlanningError",
    "SampledPath",
    "check_path",
    "known_kinds",
    "planner_class",
]

FloatArray = NDArray[np.float64]
ENDPOINT_TOLERANCE_CM = 1e-6


class PlanningError(HarnessError):
    """A planner could not produce an acceptable path."""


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
    """A planned Cartesian path, before it is checked.

    Attributes:
        u: curve parameter of each sample, shape (N,) (planner-specific units).
        xy: tip positions, shape (N, 2) [cm].
    """

    u: FloatArray
    xy: FloatArray


@dataclass(frozen=True)
class PathCheck:
    """The validation of a path against the workspace analysis.

    Attributes:
        q: joint angles of each sample on the arm's IK branch, shape (N, 2) [rad].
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
        path: the sampled Cartesian path.
        check: its validation, with the joint angles.
    """

    planner: str
    kind: str
    path: SampledPath
    check: PathCheck


def check_path(scenario: Scenario, planner: str, path: SampledPath) -> PathCheck:
    """Check every sample of a path the way the workspace analysis classifies a point.

    The path must start at the scenario's start and end at its goal, and each sample must be
    acceptable: reachable on the arm's IK branch, inside the joint limits, and with both links
    clear of every obstacle.

    Raises:
        PathRejected: naming the first offending sample and, for a collision, the obstacle.
        PlanningError: the path does not start at the start or end at the goal.
    """
    xy = path.xy
    for label, idx, target in (("start", 0, scenario.start), ("goal", -1, scenario.goal)):
        gap = float(np.hypot(*(xy[idx] - np.asarray(target))))
        if gap > ENDPOINT_TOLERANCE_CM:
            raise PlanningError(
                f"planner {planner!r}: the path's {'first' if idx == 0 else 'last'} sample "
                f"({xy[idx][0]:.4f}, {xy[idx][1]:.4f}) cm misses the scenario's {label} "
                f"{tuple(target)} by {gap:.4g} cm"
            )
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

    Subclasses set ``kind``, parse their inputs in :meth:`from_fields` and build the path in
    :meth:`generate`; :meth:`plan` adds the shared validation.
    """

    kind: ClassVar[str]

    def __init__(self, name: str) -> None:
        self.name = name

    @classmethod
    @abstractmethod
    def from_fields(cls, name: str, fields: Fields) -> Self:
        """Build the planner from its scenario table; errors name the file and the field."""

    @abstractmethod
    def generate(self, scenario: Scenario) -> SampledPath:
        """Compute the Cartesian path, unchecked."""

    @abstractmethod
    def inputs(self) -> dict[str, Any]:
        """The planner's inputs as plain JSON-able data, for result metadata."""

    def plan(self, scenario: Scenario) -> PlanResult:
        """Generate the path and check it.

        Raises:
            PathRejected: the path leaves the acceptable area.
            PlanningError: the path misses the start or goal.
        """
        path = self.generate(scenario)
        return PlanResult(self.name, self.kind, path, check_path(scenario, self.name, path))


@cache
def _registry() -> dict[str, type[Planner]]:
    found: dict[str, type[Planner]] = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        cls = getattr(module, "PLANNER", None)
        if isinstance(cls, type) and issubclass(cls, Planner):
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

"""Why planning failed: no path (with its reason), a path that leaves the free space."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from harness.core.errors import HarnessError
from harness.core.workspace import PointClass

if TYPE_CHECKING:
    pass

FloatArray = NDArray[np.float64]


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

"""What a planner returns: the sampled path, its statistics, and the checked result."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    pass

FloatArray = NDArray[np.float64]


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

"""What a successful run produced: the scenario, the checked path, the trajectory, its
certificate and the time each stage took.

It sits below :mod:`harness.bench.run`, which makes it (and re-exports both names), and
:mod:`harness.bench.metrics`, whose metrics are computed from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from harness.core.certificate import MotionCertificate
from harness.core.polyline import Curvature, discrete_curvature
from harness.core.scenario import Scenario
from harness.core.trajectory import Trajectory
from planners import Planner, PlanResult, PlanStats

__all__ = ["RunResult", "StageTime"]


@dataclass(frozen=True)
class StageTime:
    """Wall-clock time of one stage over repeated runs.

    Attributes:
        median_ms: median [ms].
        p25_ms: 25th percentile [ms].
        p75_ms: 75th percentile [ms].
        repeats: number of timed runs.
    """

    median_ms: float
    p25_ms: float
    p75_ms: float
    repeats: int


@dataclass(frozen=True)
class RunResult:
    """Everything one scenario-planner run produces.

    Attributes:
        scenario: the scenario.
        plan: the checked path.
        trajectory: the timed trajectory.
        arc_length_cm: true arc length of the planned curve [cm], or NaN for a polyline planner.
        polyline_length_cm: length of the polyline through the path samples [cm].
        times: stage name ("planning", "validation", "trajectory") to timing.
        motion: the continuous certificate of the re-timed trajectory, samples and between;
            its ``min_clearance_cm`` is the clearance that is reported.
        planner: the planner that ran, built from the scenario's table.
    """

    scenario: Scenario
    plan: PlanResult
    trajectory: Trajectory
    arc_length_cm: float
    polyline_length_cm: float
    times: dict[str, StageTime]
    motion: MotionCertificate
    planner: Planner | None = None

    @property
    def stats(self) -> PlanStats:
        """The statistics of the planning run whose path was kept."""
        return self.plan.stats

    @property
    def min_clearance_cm(self) -> float:
        """Certified smallest clearance of the written trajectory, between samples too [cm]."""
        return self.motion.min_clearance_cm

    @cached_property
    def tip_curvature(self) -> Curvature:
        """The discrete curvature of the planned tip path, computed once per run [1/cm]."""
        return discrete_curvature(self.plan.path.xy)

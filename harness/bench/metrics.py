"""The quality metrics of a run: one registry, :data:`METRICS`, and the record they fill.

A :class:`Metric` is a number computed from a successful run's
:class:`~harness.bench.result.RunResult` (its scenario, checked path, trajectory, certificate
and planner): a name with its unit last (``length_cm``, ``motion_time_s``), a one-line
meaning and a type, float or int. :func:`harness.bench.run.run_once` computes every
registered metric of every run and keeps them in its :class:`RunRecord`.

The metrics that every table of runs has always had are fields of the record, and each table
places them in its own columns (the sweep names one ``smoothness_per_cm`` and keeps no joint
length; the planner table's runs name one ``tip_length_cm`` and keep no arc length). Any other
registered metric (:func:`extra_metrics`) is in the record's ``metrics`` mapping and adds a
column of its own name, after the existing ones, to the sweep's rows and Parquet schema
(:func:`harness.sweep.storage.columns`), to the planner table's ``planner_runs.csv`` and
to Table 3's rows.
Adding a metric is one function and one line in :data:`METRICS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

from harness.core.drive import Drive, load_drive
from harness.core.polyline import polyline_length
from harness.core.torque import torque_check
from harness.core.torque_law import time_parameterise_torque

if TYPE_CHECKING:
    from harness.bench.result import RunResult

__all__ = [
    "METRICS",
    "Metric",
    "RunRecord",
    "extra_metrics",
    "record_metrics",
    "torque_margin",
    "torque_motion_time_s",
]


@dataclass(frozen=True)
class Metric:
    """One quality metric: a number per successful run.

    Attributes:
        name: its name, the unit last (``length_cm``, ``motion_time_s``; a count has none);
            the record's key and the column of every table of runs.
        meaning: one line: what it measures, the unit in brackets.
        of: computes it from a successful run.
        dtype: ``float``, or ``int`` for a count: its column is float64 or int64, and a
            failed run's value is NaN or 0.
    """

    name: str
    meaning: str
    of: Callable[[RunResult], float]
    dtype: type[float] | type[int] = float

    def __post_init__(self) -> None:
        if not (self.name.isidentifier() and self.name.islower()):
            raise ValueError(f"a metric's name is a lower-case identifier (got {self.name!r})")
        if self.dtype not in (float, int):
            raise ValueError(f"metric {self.name}: dtype is float or int (got {self.dtype!r})")

    @property
    def missing(self) -> float:
        """A failed run's value: NaN, or 0 for a count."""
        return math.nan if self.dtype is float else 0

    def measure(self, run: RunResult) -> float:
        """Its value for a successful run, as its type."""
        return self.dtype(self.of(run))


def _drive_of(run: RunResult) -> Drive:
    """The run's motors and link masses: its scenario's hardware record."""
    return run.scenario.drive if run.scenario.drive is not None else load_drive()


def torque_margin(run: RunResult) -> float:
    """The smallest torque margin of the written trajectory over both joints: pull-out torque
    at each moment's step rate over the torque the motion needs there
    (:func:`harness.core.torque.torque_check`); below the hardware record's safety factor,
    ``hw.replay`` refuses the trajectory."""
    t = run.trajectory
    return torque_check(_drive_of(run), run.scenario.arm, t.time_s, t.q_rad).margin


def torque_motion_time_s(run: RunResult) -> float:
    """The motion time of the run's checked path under the torque-limited time law [s]
    (:mod:`harness.core.torque_law`), whichever law the scenario times with; NaN where the
    motors cannot move the arm at all."""
    if run.scenario.time_law == "torque":
        return run.trajectory.duration_s
    try:
        timed = time_parameterise_torque(
            run.scenario.arm, _drive_of(run), run.plan.check.q, run.plan.path.xy
        )
    except ValueError:
        return math.nan
    return float(timed.time_s[-1])


#: Every per-run quality metric, in the order the tables list them.
METRICS: tuple[Metric, ...] = (
    Metric(
        "length_cm",
        "length of the polyline through the path's tip samples [cm]",
        lambda run: run.polyline_length_cm,
    ),
    Metric(
        "arc_length_cm",
        "true arc length of a curve planner's curve [cm], else NaN",
        lambda run: run.arc_length_cm,
    ),
    Metric(
        "joint_length_rad",
        "length of the joint path, Euclidean in (theta1, theta2) [rad]",
        lambda run: polyline_length(run.plan.check.q),
    ),
    Metric(
        "min_clearance_cm",
        "certified smallest clearance of the written trajectory, between samples too [cm]",
        lambda run: run.min_clearance_cm,
    ),
    Metric(
        "max_curvature_per_cm",
        "largest discrete curvature of the tip path [1/cm]",
        lambda run: run.tip_curvature.max_per_cm,
    ),
    Metric(
        "curvature_sq_integral_per_cm",
        "integral of curvature squared along the tip path [1/cm]",
        lambda run: run.tip_curvature.squared_integral_per_cm,
    ),
    Metric(
        "motion_time_s",
        "duration of the time-optimal trajectory under the scenario's time law [s]",
        lambda run: run.trajectory.duration_s,
    ),
    Metric(
        "torque_margin",
        "smallest pull-out over required torque of the written trajectory, both joints",
        torque_margin,
    ),
    Metric(
        "torque_motion_time_s",
        "duration of the same path under the torque-limited time law [s], NaN if refused",
        torque_motion_time_s,
    ),
)


@dataclass(frozen=True)
class RunRecord:
    """The metrics of one run, flat (one row of a table, as OMPL's benchmark log keeps one).

    Attributes:
        scenario: scenario name.
        planner: planner name in the scenario.
        kind: planner kind.
        seed: planning seed.
        success: whether a path was found, checked, timed and certified.
        failure: "" on success, else one word of :data:`harness.bench.run.FAILURES`.
        failure_detail: "" on success, else one sentence (the error's message).
        budget_ended: for ``no_path_budget``, which budget ended the run ("time" or
            "work"); else "".
        budget_s: the wall-clock planning budget the run had [s].
        budget_checks: its work budget in pose validity checks, 0 if none.
        budget_iterations: its work budget in planner iterations, 0 if none.
        iterations: the planner's iterations.
        states: states in its graph or tree.
        collision_checks: validity checks it made.
        samples: samples of the planned path.
        plan_time_ms: wall-clock time of ``Planner.solve`` (the median over repeats) [ms].
        plan_time_p25_ms: its 25th percentile over repeats (the median for one run) [ms].
        plan_time_p75_ms: its 75th percentile [ms].
        planner_time_s: the planning time the planner itself reports [s].
        simplification_time_s: path simplification time the planner reports [s], else NaN.
        history: (time [s], best length [cm]) pairs of an anytime planner.
        length_cm, arc_length_cm, joint_length_rad, min_clearance_cm, max_curvature_per_cm,
            curvature_sq_integral_per_cm, motion_time_s: the metrics of :data:`METRICS` of
            those names.
        metrics: every other metric of :data:`METRICS`, by name.

    A failed run's metrics are NaN (0 for a count), whichever stage it failed at, as a
    table of runs counts only successful runs' figures.
    """

    scenario: str
    planner: str
    kind: str
    seed: int
    success: bool
    failure: str = ""
    failure_detail: str = ""
    budget_ended: str = ""
    budget_s: float = math.nan
    budget_checks: int = 0
    budget_iterations: int = 0
    iterations: int = 0
    states: int = 0
    collision_checks: int = 0
    samples: int = 0
    plan_time_ms: float = math.nan
    plan_time_p25_ms: float = math.nan
    plan_time_p75_ms: float = math.nan
    planner_time_s: float = math.nan
    simplification_time_s: float = math.nan
    history: tuple[tuple[float, float], ...] = field(default=(), repr=False)
    length_cm: float = math.nan
    arc_length_cm: float = math.nan
    joint_length_rad: float = math.nan
    min_clearance_cm: float = math.nan
    max_curvature_per_cm: float = math.nan
    curvature_sq_integral_per_cm: float = math.nan
    motion_time_s: float = math.nan
    metrics: Mapping[str, float] = field(default_factory=dict, hash=False)


def extra_metrics() -> tuple[Metric, ...]:
    """The registered metrics that are not fields of :class:`RunRecord`: those in its
    ``metrics``, each a column of its own in every table of runs."""
    own = {f.name for f in fields(RunRecord)}
    return tuple(m for m in METRICS if m.name not in own)


def record_metrics(run: RunResult | None) -> dict[str, Any]:
    """The :class:`RunRecord` keywords that hold the registered metrics of a run.

    Args:
        run: a successful run; None for a failed one.

    Returns:
        Each metric that is a field of the record, by name, and ``metrics``: every other one.
        For a failed run, only ``metrics``, each NaN or 0 (the fields' defaults are too).
    """
    extra = extra_metrics()
    if run is None:
        return {"metrics": {m.name: m.missing for m in extra}}
    values = {m.name: m.measure(run) for m in METRICS}
    extras = {m.name: values.pop(m.name) for m in extra}
    return {**values, "metrics": extras}

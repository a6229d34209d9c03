"""One run: a planner of a scenario with one seed, from planning to a certified trajectory.

:func:`run_once` is the one run that every caller makes: ``python -m harness plan``, Table 3
(:mod:`harness.bench.table3`), the planner table (:mod:`harness.bench.planner_table`) and a
sweep's run (:func:`harness.sweep.engine.run_planner`). It plans (outside the budget, numba's
kernels are compiled or loaded first), checks every sample, applies the time law and
certifies the written trajectory between its samples too, and returns a
:class:`RunOutcome`: a flat :class:`RunRecord` of the run's metrics (the planner's
statistics, the stage times, and every quality metric registered in
:data:`harness.bench.metrics.METRICS`), and the :class:`RunResult` when the run succeeded.

A failed run is not an exception: its record names one word of :data:`FAILURES` and keeps
the exception, so that each caller chooses what a failure does (the command line and
Table 3 raise it again, the planner table and the sweep record it). As in OMPL's
``Benchmark``, hooks run before planning (``pre_run``) and after each run (``post_run``, with
its outcome: Table 3 replays the trajectory in MuJoCo there).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from harness.bench.metrics import RunRecord, record_metrics
from harness.bench.result import RunResult, StageTime
from harness.core.certificate import MotionCertificate, certify_joint_path
from harness.core.errors import HarnessError
from harness.core.polyline import polyline_length
from harness.core.scenario import Scenario
from harness.core.timelaw import trajectory_from_path
from harness.core.trajectory import Trajectory
from planners import (
    NO_PATH_REASONS,
    NoPath,
    PathCheck,
    PathRejected,
    Planner,
    PlanningError,
    PlanResult,
    PlanStats,
    Solution,
    build_planner,
    check_path,
)
from planners.warmup import warm_kernels

__all__ = [
    "FAILURES",
    "PostRunHook",
    "PreRunHook",
    "RunOutcome",
    "RunRecord",
    "RunResult",
    "StageTime",
    "TrajectoryCollides",
    "certify_trajectory",
    "plan_scenario",
    "run_once",
    "time_stage",
    "trajectory_meta",
]

#: Why a run failed, one word each (a record's ``failure``; "" when it succeeded):
#:
#: - ``no_path_REASON``, REASON one of the planners' ``NO_PATH_REASONS``: the planner found
#:   no path (``no_path_budget``: its budget ran out; ``no_path_disconnected``: start and
#:   goal lie in different parts of the free space; ...);
#: - ``path_rejected``: a sample of the path leaves the acceptable area;
#: - ``trajectory_collides``: the re-timed trajectory collides at or between its samples;
#: - ``planning_error``: the path misses the start or the goal, or another planning error;
#: - ``error``: anything else the planner raised (a bug in it, not a verdict).
FAILURES: tuple[str, ...] = (
    *(f"no_path_{reason}" for reason in NO_PATH_REASONS),
    "path_rejected",
    "trajectory_collides",
    "planning_error",
    "error",
)
#: The longest ``failure_detail`` of an ``error`` [characters].
ERROR_DETAIL_CHARS = 500

T = TypeVar("T")


def time_stage(fn: Callable[[], T], repeats: int) -> tuple[T, StageTime]:
    """Time ``fn`` under ``perf_counter``: once when ``repeats`` <= 1, else after a warm-up run."""
    samples = []
    if repeats <= 1:
        t0 = time.perf_counter()
        result = fn()
        samples.append((time.perf_counter() - t0) * 1e3)
        return result, StageTime(samples[0], samples[0], samples[0], 1)
    result = fn()
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    p25, med, p75 = np.percentile(samples, [25, 50, 75])
    return result, StageTime(float(med), float(p25), float(p75), repeats)


class TrajectoryCollides(HarnessError):
    """The re-timed trajectory leaves the acceptable area although the planned samples do not."""


def certify_trajectory(
    scenario: Scenario, planner: str, trajectory: Trajectory
) -> MotionCertificate:
    """Certify the trajectory as written: every sample and the joint motion between them.

    Raises:
        TrajectoryCollides: a pose of the motion is outside the joint limits or closer to an
            obstacle than the scenario's ``[task] min_clearance_cm`` (0 by default: touching),
            or a step cannot be certified.
    """
    cert = certify_joint_path(
        scenario.arm, scenario.obstacles, trajectory.q_rad, margin_cm=scenario.min_clearance_cm
    )
    if not cert.ok:
        t = trajectory.time_s
        i = cert.first_bad_segment
        what = (
            "is not collision-free"
            if scenario.min_clearance_cm == 0.0
            else f"does not keep the scenario's min_clearance_cm = {scenario.min_clearance_cm:g}"
        )
        raise TrajectoryCollides(
            f"planner {planner!r}: the re-timed trajectory {what} between t = {t[i]:.3f} s "
            f"and {t[min(i + 1, t.size - 1)]:.3f} s: {cert.reason}; more path samples make "
            "it follow the planned path more closely"
        )
    return cert


def trajectory_meta(
    scenario: Scenario, plan: PlanResult, planner: Planner | None = None
) -> dict[str, Any]:
    """The metadata a trajectory file carries so that a replay can find and check its inputs."""
    if planner is None:
        planner = build_planner(scenario, plan.planner)
    return {
        "scenario": scenario.name,
        "scenario_sha256": scenario.digest,
        "planner": plan.planner,
        "planner_kind": plan.kind,
        "inputs": planner.inputs(),
        "link_lengths_cm": list(scenario.arm.link_lengths),
        "link_radius_cm": scenario.arm.link_radius,
        "joint_limits_rad": [list(scenario.arm.shoulder_limits), list(scenario.arm.elbow_limits)],
        "max_velocity_rad_s": list(scenario.arm.max_velocity),
        "max_acceleration_rad_s2": list(scenario.arm.max_acceleration),
        "configuration": scenario.arm.elbow.value,
        "units": {"time_s": "s", "q_rad": "rad", "xy_cm": "cm"},
    }


@dataclass(frozen=True)
class RunOutcome:
    """What :func:`run_once` returns: the record, and the result or the error.

    Attributes:
        record: the run's metrics.
        result: everything the run produced, when it succeeded; else None.
        error: the exception that ended a failed run; else None.
        planner: the planner that ran.
    """

    record: RunRecord
    result: RunResult | None
    error: Exception | None
    planner: Planner

    @property
    def ok(self) -> bool:
        """Whether the run succeeded."""
        return self.result is not None

    def unwrap(self) -> RunResult:
        """The result of a successful run.

        Raises:
            Exception: the run's own error (``NoPath``, ``PathRejected``,
                ``TrajectoryCollides``, ``PlanningError``, or the planner's bug), unchanged.
        """
        if self.result is None:
            assert self.error is not None
            raise self.error
        return self.result


#: Called before planning, untimed, with the scenario, the planner and the seed.
PreRunHook = Callable[[Scenario, Planner, int], None]
#: Called after each run, successful or not, with its outcome.
PostRunHook = Callable[[RunOutcome], None]


def _failure_of(error: Exception) -> tuple[str, str, str]:
    """The (failure word, detail, budget_ended) of an exception that ended a run."""
    if isinstance(error, NoPath):
        return f"no_path_{error.reason}", str(error), error.budget_kind
    if isinstance(error, PathRejected):
        return "path_rejected", str(error), ""
    if isinstance(error, TrajectoryCollides):
        return "trajectory_collides", str(error), ""
    if isinstance(error, PlanningError):
        return "planning_error", str(error), ""
    return "error", f"{type(error).__name__}: {error}"[:ERROR_DETAIL_CHARS], ""


def _planning_metrics(solution: Solution, timing: StageTime) -> dict[str, Any]:
    stats: PlanStats = solution.stats
    return {
        "samples": len(solution.path.xy),
        "plan_time_ms": timing.median_ms,
        "plan_time_p25_ms": timing.p25_ms,
        "plan_time_p75_ms": timing.p75_ms,
        "planner_time_s": stats.time_s,
        "simplification_time_s": float(stats.extra.get("simplification_time_s", math.nan)),
        "iterations": stats.iterations,
        "states": stats.states,
        "collision_checks": stats.collision_checks,
        "history": stats.history,
    }


def run_once(
    scenario: Scenario,
    planner_name: str,
    *,
    planner: Planner | None = None,
    seed: int = 0,
    repeats: int = 0,
    budget_s: float | None = None,
    pre_run: Sequence[PreRunHook] = (),
    post_run: Sequence[PostRunHook] = (),
) -> RunOutcome:
    """Run one planner of a scenario with one seed: plan, check, time law, certificate.

    Stages (planning, validation, time law) are timed under ``perf_counter``; with
    ``repeats`` > 1 each runs once untimed, then ``repeats`` times timed. The planner's numba
    kernels are compiled or loaded before planning, outside its budget.

    Args:
        scenario: the scenario.
        planner_name: a ``[planners.NAME]`` of the scenario.
        planner: the planner already built from that table (built here when None).
        seed: the planning seed.
        repeats: timed repetitions per stage (0 or 1: each stage runs once, timed once).
        budget_s: planning budget [s]; the planner's own ``budget_s`` when None.
        pre_run: hooks called before planning, in order.
        post_run: hooks called after the run, in order, with its outcome.

    Returns:
        The outcome: the record, and the result or the error. A failure of the run (no
        path, a rejected path, a colliding trajectory, an error the planner raised) is in
        the outcome, not raised.

    Raises:
        ScenarioError: no such planner in the scenario, or a bad planner table (only when
            ``planner`` is None: the run does not start).
        MemoryError: the run ran out of memory.
    """
    if planner is None:
        planner = build_planner(scenario, planner_name)
    built = planner
    budget = planner.budget_s if budget_s is None else budget_s
    ident: dict[str, Any] = {
        "scenario": scenario.name,
        "planner": planner_name,
        "kind": planner.kind,
        "seed": seed,
        "budget_s": budget,
        "budget_checks": planner.budget.checks or 0,
        "budget_iterations": planner.budget.iterations or 0,
    }
    warm_kernels([planner.kind])
    for hook in pre_run:
        hook(scenario, planner, seed)
    times: dict[str, StageTime] = {}
    try:
        solution, times["planning"] = time_stage(
            lambda: built.solve(scenario, budget_s=budget, seed=seed), repeats
        )
        path = solution.path
        check: PathCheck
        check, times["validation"] = time_stage(
            lambda: check_path(scenario, planner_name, path), repeats
        )
        plan = PlanResult(planner_name, planner.kind, path, check, solution.stats)
        meta = trajectory_meta(scenario, plan, planner)
        trajectory, times["trajectory"] = time_stage(
            lambda: trajectory_from_path(
                scenario.arm,
                check.q,
                path.xy,
                meta,
                scenario_file=scenario.source,
                time_law=scenario.time_law,
                drive=scenario.drive,
            ),
            repeats,
        )
        motion = certify_trajectory(scenario, planner_name, trajectory)
    except MemoryError:
        raise
    except Exception as e:  # every failure of the run is its record
        failure, detail, ended = _failure_of(e)
        record = RunRecord(
            **ident,
            success=False,
            failure=failure,
            failure_detail=detail,
            budget_ended=ended,
            **record_metrics(None),
        )
        outcome = RunOutcome(record, None, e, planner)
    else:
        curve = getattr(planner, "curve", None)
        result = RunResult(
            scenario=scenario,
            plan=plan,
            trajectory=trajectory,
            arc_length_cm=curve.arc_length() if curve is not None else math.nan,
            polyline_length_cm=polyline_length(path.xy),
            times=times,
            motion=motion,
            planner=planner,
        )
        record = RunRecord(
            **ident,
            success=True,
            **_planning_metrics(solution, times["planning"]),
            **record_metrics(result),
        )
        outcome = RunOutcome(record, result, None, planner)
    for post in post_run:
        post(outcome)
    return outcome


def plan_scenario(
    scenario: Scenario,
    planner_name: str,
    *,
    repeats: int = 0,
    planner: Planner | None = None,
    budget_s: float | None = None,
    seed: int = 0,
) -> RunResult:
    """:func:`run_once`, raising a failure: the result of a run that must succeed.

    Raises:
        ScenarioError: no such planner in the scenario, or a bad planner table.
        NoPath: the planner found no path.
        PathRejected: the path leaves the acceptable area.
        PlanningError: the path misses the start or the goal.
        TrajectoryCollides: the re-timed trajectory collides between or at its samples.
    """
    return run_once(
        scenario, planner_name, planner=planner, seed=seed, repeats=repeats, budget_s=budget_s
    ).unwrap()

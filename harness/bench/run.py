"""One run of the paper's pipeline: workspace analysis, planning, validation, time law."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from harness.core.certificate import MotionCertificate, certify_joint_path
from harness.core.errors import HarnessError
from harness.core.scenario import Scenario
from harness.core.timelaw import trajectory_from_path
from harness.core.trajectory import Trajectory
from harness.core.workspace import WorkspaceMap, analyse_workspace
from planners import Planner, PlanResult, PlanStats, build_planner, check_path
from planners.warmup import warm_kernels

__all__ = [
    "RunResult",
    "StageTime",
    "TrajectoryCollides",
    "certify_trajectory",
    "plan_scenario",
    "polyline_length",
    "time_stage",
]

T = TypeVar("T")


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


def polyline_length(xy: np.ndarray) -> float:
    """Length of the polyline through samples of shape (N, 2) [cm]."""
    return float(np.hypot(*np.diff(np.asarray(xy, dtype=float), axis=0).T).sum())


@dataclass(frozen=True)
class RunResult:
    """Everything one scenario-planner run produces.

    Attributes:
        scenario: the scenario.
        plan: the checked path.
        trajectory: the timed trajectory.
        arc_length_cm: true arc length of the planned curve [cm], or NaN for a polyline planner.
        polyline_length_cm: length of the polyline through the path samples [cm].
        times: stage name ("workspace", "planning", "validation", "trajectory") to timing.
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


def plan_scenario(
    scenario: Scenario,
    planner_name: str,
    *,
    repeats: int = 0,
    workspace: WorkspaceMap | None = None,
    planner: Planner | None = None,
    budget_s: float | None = None,
    seed: int = 0,
) -> RunResult:
    """Plan one scenario with one of its planners, check the path and time it.

    Args:
        scenario: the scenario.
        planner_name: a ``[planners.NAME]`` of the scenario.
        repeats: timed repetitions per stage (0 or 1: each stage runs once, timed once).
        workspace: a workspace map already computed, to skip timing that stage.
        planner: the planner already built from that table (built here when None).
        budget_s: planning budget [s]; the planner's own ``budget_s`` when None.
        seed: the planning seed.

    Raises:
        ScenarioError: no such planner in the scenario, or a bad planner table.
        NoPath: the planner found no path.
        PathRejected: the path leaves the acceptable area.
        PlanningError: the path misses the start or the goal.
        TrajectoryCollides: the re-timed trajectory collides between or at its samples.
    """
    if planner is None:
        planner = build_planner(scenario, planner_name)
    budget = planner.budget_s if budget_s is None else budget_s
    built = planner
    # numba's compilation (or cache load) is not planning: done here, outside the budget.
    warm_kernels([planner.kind])
    times: dict[str, StageTime] = {}
    if workspace is None:
        _, times["workspace"] = time_stage(lambda: analyse_workspace(scenario), repeats)
    solution, times["planning"] = time_stage(
        lambda: built.solve(scenario, budget_s=budget, seed=seed), repeats
    )
    path = solution.path
    check, times["validation"] = time_stage(
        lambda: check_path(scenario, planner_name, path), repeats
    )
    plan = PlanResult(planner_name, planner.kind, path, check, solution.stats)
    meta = trajectory_meta(scenario, plan, planner)
    trajectory, times["trajectory"] = time_stage(
        lambda: trajectory_from_path(
            scenario.arm, check.q, path.xy, meta, scenario_file=scenario.source
        ),
        repeats,
    )
    motion = certify_trajectory(scenario, planner_name, trajectory)
    curve = getattr(planner, "curve", None)
    arc = curve.arc_length() if curve is not None else float("nan")
    return RunResult(
        scenario=scenario,
        plan=plan,
        trajectory=trajectory,
        arc_length_cm=arc,
        polyline_length_cm=polyline_length(path.xy),
        times=times,
        motion=motion,
        planner=planner,
    )

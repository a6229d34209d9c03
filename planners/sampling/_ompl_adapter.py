"""The bridge to OMPL's Python bindings: a 2-D state space, our validity checker, one run.

OMPL sees the problem as its planners expect it (a bounded R^2 state space, a state validity
checker and OMPL's discrete motion validator at a stated resolution) and never the scenario.
Validity is :mod:`harness.core.checker`, called once per state through a Python callable.

Two state spaces:

- ``tip``: the tip position (x, y) [cm] inside the scenario's workspace rectangle; a state is
  the pose of the scenario's IK branch, valid when ``classify_points`` calls it acceptable.
- ``joint``: (theta1, theta2) [rad] inside the joint limits (both IK branches are allowed).

The motion resolution is one length for both: between two checked states of a motion, the
tip moves at most ``resolution_cm`` in tip space, and no point of either link moves more
than ``resolution_cm`` in joint space (a joint step dq moves a link point by at most
(l1 + l2)|dq1| + l2|dq2| <= sqrt((l1 + l2)^2 + l2^2) |dq| [cm]).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob  # type: ignore[import-untyped]
from ompl import geometric as og
from ompl import util as ou

from harness.core.checker import FastChecker, joint_valid, tip_valid
from harness.core.kinematics import forward_kinematics, inverse_kinematics

if TYPE_CHECKING:
    from harness.core.scenario import Scenario

__all__ = [
    "ANYTIME",
    "PLANNERS",
    "SAMPLE_STEP_CM",
    "SPACES",
    "OmplRun",
    "arm_motion_bound_cm_per_rad",
    "densify",
    "run_ompl",
    "tip_length_cm",
]

FloatArray = NDArray[np.float64]

PLANNERS: dict[str, Callable[[Any], Any]] = {
    "rrt_connect": og.RRTConnect,
    "rrt_star": og.RRTstar,
    "informed_rrt_star": og.InformedRRTstar,
    "bit_star": og.BITstar,
    "prm_star": og.PRMstar,
}
# Planners that keep improving their best path until the budget is spent.
ANYTIME = frozenset({"rrt_star", "informed_rrt_star", "bit_star", "prm_star"})
SPACES = ("tip", "joint")
# An anytime run is cut into this many slices (at least MIN_SLICE_S each); after each
# slice the best path's length goes into the convergence history.
HISTORY_SLICES = 40
MIN_SLICE_S = 0.005
# Paths come back sampled this finely: the tip (tip space) or any link point (joint space)
# moves at most this far between samples [cm].
SAMPLE_STEP_CM = 0.25


def arm_motion_bound_cm_per_rad(l1: float, l2: float) -> float:
    """Largest motion of any link point per unit joint-space distance, sqrt((l1+l2)^2+l2^2)."""
    return math.hypot(l1 + l2, l2)


def densify(vertices: FloatArray, step: float) -> FloatArray:
    """Points along a polyline, no two consecutive ones further apart than ``step``.

    Args:
        vertices: the polyline's vertices, shape (K, 2) (any unit).
        step: the largest spacing, in the vertices' unit, > 0.

    Returns:
        The vertices with evenly spaced points inserted on each segment, shape (N, 2);
        every vertex is kept exactly.
    """
    parts = [vertices[:1]]
    for a, b in itertools.pairwise(vertices):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step))
        t = np.arange(1, n + 1)[:, None] / n
        parts.append(a + t * (b - a))
    out = np.concatenate(parts)
    out[-1] = vertices[-1]
    return out


def tip_length_cm(xy: FloatArray) -> float:
    """Length of a sampled tip path, shape (N, 2) [cm]."""
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


@dataclass(frozen=True)
class OmplRun:
    """What one OMPL run gives back, before it becomes a :class:`planners.Solution`.

    Attributes:
        solved: whether OMPL found an exact solution (an approximate one is not a success).
        status: OMPL's planner status as text.
        vertices: the path's states, shape (K, 2), in the space's units ([cm] tip, [rad]
            joint); after simplification when it was asked for; empty when unsolved.
        raw_vertices: the states before simplification, shape (K0, 2).
        solve_time_s: wall-clock time in OMPL's solve calls [s].
        simplification_time_s: wall-clock time of the path simplification [s] (0 without).
        checks: state validity checks during planning.
        simplification_checks: state validity checks during simplification.
        states: vertices in the planner's graph or tree.
        iterations: the planner's iteration count where OMPL exposes it, else 0.
        history: (time [s], tip length [cm]) of OMPL's best path after each slice with an
            exact solution; in joint space OMPL ranks by joint length, so the tip length of
            its best path can rise.
    """

    solved: bool
    status: str
    vertices: FloatArray
    raw_vertices: FloatArray
    solve_time_s: float
    simplification_time_s: float
    checks: int
    simplification_checks: int
    states: int
    iterations: int
    history: tuple[tuple[float, float], ...] = field(default=())


class _CountingValidity:
    """A state validity callable for OMPL that counts its calls; one per run."""

    def __init__(self, space: str, checker: FastChecker) -> None:
        self.calls = 0
        kernel = tip_valid if space == "tip" else joint_valid
        arm, table = checker.arm_row, checker.obstacle_table

        def valid(state: Any) -> bool:
            self.calls += 1
            return bool(kernel(state[0], state[1], arm, table))

        self.valid = valid
        # The first call loads (or compiles) the kernel; keep that out of the planning budget.
        kernel(0.0, 0.0, arm, table)


def _state_space(scenario: Scenario, space: str) -> Any:
    if space == "tip":
        (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    else:
        (x0, x1), (y0, y1) = scenario.arm.shoulder_limits, scenario.arm.elbow_limits
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1)
    rv = ob.RealVectorStateSpace(2)
    rv.setBounds(bounds)
    return rv


def _endpoints(scenario: Scenario, space: str) -> tuple[FloatArray, FloatArray]:
    pts = np.array([scenario.start, scenario.goal], dtype=float)
    if space == "joint":
        pts = inverse_kinematics(scenario.arm, pts)
    return pts[0], pts[1]


def _state(rv: Any, values: FloatArray) -> Any:
    s = rv.allocState()
    s[0], s[1] = float(values[0]), float(values[1])
    return s


def _vertices(path: Any) -> FloatArray:
    return np.array([(s[0], s[1]) for s in path.getStates()], dtype=float).reshape(-1, 2)


def tip_path(scenario: Scenario, space: str, vertices: FloatArray, step_cm: float) -> FloatArray:
    """Sample a planned polyline as tip positions at most ``step_cm`` apart (bounded for joint).

    Args:
        scenario: the arm.
        space: "tip" or "joint".
        vertices: the path's states, shape (K, 2) ([cm] or [rad]).
        step_cm: the largest tip (tip space) or link-point (joint space) step [cm].

    Returns:
        In tip space the tip positions (N, 2) [cm]; in joint space the joint poses (N, 2)
        [rad], joint-linear between the vertices.
    """
    if space == "tip":
        return densify(vertices, step_cm)
    l1, l2 = scenario.arm.link_lengths
    return densify(vertices, step_cm / arm_motion_bound_cm_per_rad(l1, l2))


def _best_tip_length(scenario: Scenario, space: str, path: Any) -> float:
    v = _vertices(path)
    if space == "tip":
        return tip_length_cm(v)
    _, tip = forward_kinematics(scenario.arm, tip_path(scenario, space, v, SAMPLE_STEP_CM))
    return tip_length_cm(tip)


def _seed_ompl(seed: int) -> None:
    # OMPL refuses seed 0 and logs an error when its generator has been used before; a new
    # seed still applies to every generator created after it, which is all a run uses.
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(seed + 1)
    finally:
        ou.setLogLevel(level)


def _iterations(planner: Any) -> int:
    for name in ("numIterations", "milestoneCount"):
        fn = getattr(planner, name, None)
        if fn is not None:
            return int(fn())
    return 0


def run_ompl(
    scenario: Scenario,
    *,
    planner: str,
    space: str,
    resolution_cm: float,
    budget_s: float,
    seed: int,
    simplify: bool,
    safety_cm: float = 0.0,
    max_checks: int | None = None,
) -> OmplRun:
    """Plan from the scenario's start to its goal with one OMPL planner.

    Args:
        scenario: the problem; a valid pose keeps more than its ``min_clearance_cm`` plus
            ``safety_cm`` from every obstacle.
        planner: a key of :data:`PLANNERS`.
        space: "tip" or "joint".
        resolution_cm: motion-validation step (see the module doc) [cm], > 0.
        budget_s: wall-clock budget of the planning itself [s], > 0; simplification comes
            after it.
        seed: the run's seed, >= 0 (OMPL gets ``seed + 1``; it refuses 0).
        simplify: run OMPL's path simplifier (shortcuts and smoothing) on the solution.
        safety_cm: clearance kept on top of the scenario's margin [cm], >= 0.
        max_checks: stop planning after this many state checks as well, in one slice (no
            history); a run cut by checks before its time is up repeats exactly for a seed.
            Not for prm_star.

    Raises:
        ValueError: ``max_checks`` with prm_star.

    Returns:
        The run; ``solved`` is False when no exact solution was found within the budget.
    """
    if max_checks is not None and planner == "prm_star":
        # PRM* evaluates the termination condition in a second thread; a Python condition
        # there waits for the interpreter lock that the solving thread holds.
        raise ValueError("max_checks cannot stop prm_star (its solution thread cannot run Python)")
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_WARN)  # OMPL's info lines come once per slice
    try:
        return _run(
            scenario, planner, space, resolution_cm, budget_s, seed, simplify, safety_cm, max_checks
        )
    finally:
        ou.setLogLevel(level)


def _run(
    scenario: Scenario,
    planner: str,
    space: str,
    resolution_cm: float,
    budget_s: float,
    seed: int,
    simplify: bool,
    safety_cm: float,
    max_checks: int | None,
) -> OmplRun:
    _seed_ompl(seed)
    rv = _state_space(scenario, space)
    si = ob.SpaceInformation(rv)
    margin = scenario.min_clearance_cm + safety_cm
    checker = FastChecker.from_scenario(scenario, min_clearance_cm=margin)
    validity = _CountingValidity(space, checker)
    si.setStateValidityChecker(validity.valid)
    l1, l2 = scenario.arm.link_lengths
    step = resolution_cm if space == "tip" else resolution_cm / arm_motion_bound_cm_per_rad(l1, l2)
    si.setStateValidityCheckingResolution(step / rv.getMaximumExtent())
    si.setup()

    start, goal = _endpoints(scenario, space)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(_state(rv, start), _state(rv, goal))
    pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    algo = PLANNERS[planner](si)
    algo.setProblemDefinition(pdef)
    algo.setup()

    def stop() -> bool:
        return max_checks is not None and validity.calls >= max_checks

    history: list[tuple[float, float]] = []
    slices = 1
    if planner in ANYTIME and max_checks is None:
        slices = max(1, min(HISTORY_SLICES, math.floor(budget_s / MIN_SLICE_S)))
    status: Any = None
    t0 = time.perf_counter()
    for k in range(slices):
        remaining = budget_s * (k + 1) / slices - (time.perf_counter() - t0)
        if remaining > 0.0:
            ptc = ob.timedPlannerTerminationCondition(remaining)
            if max_checks is not None:
                ptc = ob.plannerOrTerminationCondition(ptc, ob.PlannerTerminationCondition(stop))
            status = algo.solve(ptc)
        if pdef.hasExactSolution():
            elapsed = time.perf_counter() - t0
            history.append((elapsed, _best_tip_length(scenario, space, pdef.getSolutionPath())))
            if planner not in ANYTIME:
                break
        if time.perf_counter() - t0 >= budget_s or stop():
            break
    solve_time = time.perf_counter() - t0
    checks = validity.calls
    data = ob.PlannerData(si)
    algo.getPlannerData(data)
    status_text = "no call" if status is None else status.asString()
    solved = bool(pdef.hasExactSolution())
    empty = np.zeros((0, 2))
    if not solved:
        return OmplRun(
            False, status_text, empty, empty, solve_time, 0.0, checks, 0,
            int(data.numVertices()), _iterations(algo), tuple(history),
        )  # fmt: skip
    path = pdef.getSolutionPath()
    raw = _vertices(path)
    simplify_time = 0.0
    if simplify:
        t1 = time.perf_counter()
        og.PathSimplifier(si).simplifyMax(path)
        simplify_time = time.perf_counter() - t1
    return OmplRun(
        solved=True,
        status=status_text,
        vertices=_vertices(path),
        raw_vertices=raw,
        solve_time_s=solve_time,
        simplification_time_s=simplify_time,
        checks=checks,
        simplification_checks=validity.calls - checks,
        states=int(data.numVertices()),
        iterations=_iterations(algo),
        history=tuple(history),
    )

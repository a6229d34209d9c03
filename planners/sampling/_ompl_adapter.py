"""The bridge to OMPL's Python bindings: a 2-D state space, our validity checker, one run.

OMPL sees the problem as its planners expect it (a bounded R^2 state space, a state validity
checker and OMPL's discrete motion validator at a stated resolution) and never the scenario.
Validity is the compiled checker (:mod:`harness.core.checker`), called once per state through
a Python callable: a state is valid when its pose is free by the margin rule of
:mod:`harness.core.collision` (a clearance > 0 and >= the margin).

Two state spaces:

- ``tip``: the tip position (x, y) [cm] inside the scenario's workspace rectangle; a state is
  the pose of the scenario's IK branch, valid when ``classify_points`` calls it acceptable.
- ``joint``: (theta1, theta2) [rad] inside the joint limits (both IK branches are allowed).

The motion resolution is one length for both: between two checked states of a motion, the
tip moves at most ``resolution_cm`` in tip space, and no point of either link moves more
than ``resolution_cm`` in joint space (the motion certificate's bound,
:func:`harness.core.certificate.link_displacement_per_rad`, per radian of joint step).
"""

from __future__ import annotations

import contextlib
import itertools
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob  # type: ignore[import-untyped]
from ompl import geometric as og
from ompl import util as ou

from harness.core.certificate import link_displacement_per_rad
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
# Under a check budget the slices end on counts instead: at least this many checks each.
MIN_SLICE_CHECKS = 500
# Paths come back sampled this finely: the tip (tip space) or any link point (joint space)
# moves at most this far between samples [cm].
SAMPLE_STEP_CM = 0.25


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
    return densify(vertices, step_cm / link_displacement_per_rad(scenario.arm))


def _best_tip_length(scenario: Scenario, space: str, path: Any) -> float:
    v = _vertices(path)
    if space == "tip":
        return tip_length_cm(v)
    _, tip = forward_kinematics(scenario.arm, tip_path(scenario, space, v, SAMPLE_STEP_CM))
    return tip_length_cm(tip)


@contextlib.contextmanager
def _ompl_log_level(level: Any) -> Iterator[None]:
    """OMPL's log level set to ``level`` for the block, the previous one restored after it."""
    before = ou.getLogLevel()
    ou.setLogLevel(level)
    try:
        yield
    finally:
        ou.setLogLevel(before)


def _seed_ompl(seed: int) -> None:
    # OMPL refuses seed 0 and logs an error when its generator has been used before; a new
    # seed still applies to every generator created after it, which is all a run uses.
    with _ompl_log_level(ou.LOG_NONE):
        ou.RNG.setSeed(seed + 1)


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
        max_checks: stop planning after this many state checks as well; an anytime planner's
            slices then end on counts (at least ``MIN_SLICE_CHECKS`` each), so a run cut by
            checks before its time is up repeats exactly for a seed, history lengths too.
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
    with _ompl_log_level(ou.LOG_WARN):  # OMPL's info lines come once per slice
        _seed_ompl(seed)
        si, rv, validity = _space_information(scenario, space, resolution_cm, safety_cm)
        start, goal = _endpoints(scenario, space)
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(_state(rv, start), _state(rv, goal))
        pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        algo = PLANNERS[planner](si)
        algo.setProblemDefinition(pdef)
        algo.setup()
        status, history, solve_time = _solve_in_slices(
            scenario, space, planner, pdef, algo, budget_s, validity, max_checks
        )
        checks = validity.calls
        data = ob.PlannerData(si)
        algo.getPlannerData(data)
        solved = bool(pdef.hasExactSolution())
        raw = vertices = np.zeros((0, 2))
        simplify_time = 0.0
        if solved:
            path = pdef.getSolutionPath()
            raw = _vertices(path)
            if simplify:
                t1 = time.perf_counter()
                og.PathSimplifier(si).simplifyMax(path)
                simplify_time = time.perf_counter() - t1
            vertices = _vertices(path)
        return OmplRun(
            solved, "no call" if status is None else status.asString(), vertices, raw,
            solve_time, simplify_time, checks, validity.calls - checks,
            int(data.numVertices()), _iterations(algo), tuple(history),
        )  # fmt: skip


def _space_information(
    scenario: Scenario, space: str, resolution_cm: float, safety_cm: float
) -> tuple[Any, Any, _CountingValidity]:
    """OMPL's view of the problem: (space information, state space, counting validity).

    A state is valid when it keeps the scenario's margin plus ``safety_cm``; motions are
    checked every ``resolution_cm`` (module doc).
    """
    rv = _state_space(scenario, space)
    si = ob.SpaceInformation(rv)
    margin = scenario.min_clearance_cm + safety_cm
    validity = _CountingValidity(
        space, FastChecker.from_scenario(scenario, min_clearance_cm=margin)
    )
    si.setStateValidityChecker(validity.valid)
    step = resolution_cm
    if space == "joint":
        step = resolution_cm / link_displacement_per_rad(scenario.arm)
    si.setStateValidityCheckingResolution(step / rv.getMaximumExtent())
    si.setup()
    return si, rv, validity


def _solve_in_slices(
    scenario: Scenario,
    space: str,
    planner: str,
    pdef: Any,
    algo: Any,
    budget_s: float,
    validity: _CountingValidity,
    max_checks: int | None,
) -> tuple[Any, list[tuple[float, float]], float]:
    """Run the planner for ``budget_s`` [s]: an anytime one in slices, recording its best path.

    Returns:
        (OMPL's last planner status, None without a call; the best path's (time [s], tip
        length [cm]) after each slice that has an exact solution; the time spent [s]).
    """

    slice_checks = max_checks

    def stop() -> bool:
        return slice_checks is not None and validity.calls >= slice_checks

    slices = 1
    if planner in ANYTIME:
        if max_checks is None:
            slices = max(1, min(HISTORY_SLICES, math.floor(budget_s / MIN_SLICE_S)))
        else:
            slices = max(1, min(HISTORY_SLICES, max_checks // MIN_SLICE_CHECKS))
    history: list[tuple[float, float]] = []
    status: Any = None
    t0 = time.perf_counter()
    for k in range(slices):
        if max_checks is None:
            remaining = budget_s * (k + 1) / slices - (time.perf_counter() - t0)
        else:
            # Slices end on counts, so that the run (and its history's lengths) repeats for a
            # seed; the clock stays the whole budget's.
            remaining = budget_s - (time.perf_counter() - t0)
            slice_checks = max_checks * (k + 1) // slices
        if remaining > 0.0 and not stop():
            ptc = ob.timedPlannerTerminationCondition(remaining)
            if max_checks is not None:
                ptc = ob.plannerOrTerminationCondition(ptc, ob.PlannerTerminationCondition(stop))
            status = algo.solve(ptc)
        if pdef.hasExactSolution():
            elapsed = time.perf_counter() - t0
            history.append((elapsed, _best_tip_length(scenario, space, pdef.getSolutionPath())))
            if planner not in ANYTIME:
                break
        if time.perf_counter() - t0 >= budget_s or (
            max_checks is not None and validity.calls >= max_checks
        ):
            break
    return status, history, time.perf_counter() - t0

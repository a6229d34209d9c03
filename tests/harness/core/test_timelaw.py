"""The time law against TOPP-RA: the same joint path, the same limits, the same motion time.

TOPP-RA (Pham and Pham 2018, the ``toppra`` package, a test-only dependency) solves the
time-optimal path parameterisation by reachability analysis on a grid; on a fine grid its
motion time is the optimum for the path. Measured on this checkout with a 5001-point grid:
ours is 1.26% longer than TOPP-RA's on Case 2's Bezier (3.1735 s against 3.1338 s) and
1.73% on the uniform NURBS (3.5487 s against 3.4883 s); the gap is the uniform slow-down
that keeps the limits between path samples on the output grid. The test holds it within 2%.
The Fig. 4(b) NURBS is left out: it has a corner, where ours stops and TOPP-RA's single
spline through the samples would not.
"""

from __future__ import annotations

import numpy as np
import pytest
import toppra
from toppra import algorithm, constraint

from harness.bench.run import plan_scenario

#: Ours may be this much slower than TOPP-RA's optimum, as a fraction of its motion time.
SLOWER_AT_MOST = 0.02
#: ... and this much faster (the grid of TOPP-RA is not exact either); a larger gap would
#: mean that ours breaks a limit.
FASTER_AT_MOST = 0.005
GRID_POINTS = 5001


@pytest.mark.parametrize("planner", ["bezier", "nurbs_uniform"])
def test_motion_time_is_within_2_percent_of_topp_ra(case2, planner: str) -> None:
    run = plan_scenario(case2, planner)
    q = run.plan.check.q
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(run.plan.path.xy, axis=0).T))])
    v = np.asarray(case2.arm.max_velocity)
    a = np.asarray(case2.arm.max_acceleration)
    problem = algorithm.TOPPRA(
        [
            constraint.JointVelocityConstraint(np.column_stack([-v, v])),
            constraint.JointAccelerationConstraint(np.column_stack([-a, a])),
        ],
        toppra.SplineInterpolator(s, q),  # q(s) through the same samples, as ours
        gridpoints=np.linspace(0.0, s[-1], GRID_POINTS),
        parametrizer="ParametrizeConstAccel",
    )
    reference = problem.compute_trajectory(0.0, 0.0)
    assert reference is not None, "TOPP-RA found the path infeasible"
    ratio = run.trajectory.duration_s / reference.duration
    assert 1.0 - FASTER_AT_MOST <= ratio <= 1.0 + SLOWER_AT_MOST, (
        f"{run.trajectory.duration_s:.4f} s against TOPP-RA's {reference.duration:.4f} s"
    )

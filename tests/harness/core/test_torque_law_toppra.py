"""The torque law against TOPP-RA: the same joint path, the same constraints, the same motion
time.

TOPP-RA (Pham and Pham 2018, the ``toppra`` package, a test-only dependency) gets the joint
speed limits (:func:`harness.core.torque_law.speed_limits_rad_s`) and, as a custom linear
constraint, the friction-free rigid-body torques against each joint's limit line (the law's
fit, :func:`harness.core.torque_law.fit_torque_limit`):

    +-(a_j s'' + b_j x) + beta_j q'_j(s)^2 x <= alpha_j,   x = (ds/dt)^2,

with s the tip's arc length [cm], a = M(q) q'(s) and b = M(q) q''(s) + C(q, q') q'(s) from
the 2R formulas written out here (not the harness's inverse dynamics), and q(s) TOPP-RA's own
spline (scipy's) through the checked path's samples. The arm must be at rest where the path
has a corner (a tangent jump), so the path is cut there into smooth pieces, each timed by
TOPP-RA from rest to rest; the motion time is their sum.

On the shipped arm the joint speed limits bind along most of the path and the torques only
in the starts and stops (10% more inertia in TOPP-RA's constraint lengthens its motion by
0.07%), so the links' masses and inertias are also scaled by 20 and 200 (the same change:
+2.6% and +4.9%, the last near the sqrt(1.1) of a purely torque-bound motion).

Measured on this checkout with a 5001-point grid (case 1 and case 2 plan the same paths), the
output of ours against TOPP-RA's optimum, and before the final uniform slow-down that keeps
the limits on the output grid:

    path    masses  TOPP-RA    ours               before the slow-down
    Bezier  x1      2.5265 s   2.5340 s (+0.30%)  +0.20%
    Bezier  x20     3.0837 s   3.1061 s (+0.73%)  +0.23%
    Bezier  x200    8.7081 s   8.8028 s (+1.09%)  +0.42%
    NURBS   x1      2.5930 s   2.6130 s (+0.77%)  +0.47%   (one corner)
    NURBS   x20     3.9112 s   3.9301 s (+0.48%)  +0.38%
    NURBS   x200   11.8460 s  11.9428 s (+0.82%)  +0.58%

The test holds the output within 2%.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import toppra
from toppra import algorithm, constraint

from harness.bench.run import plan_scenario
from harness.core.drive import Drive
from harness.core.kinematics import Arm
from harness.core.scenario import Scenario
from harness.core.torque_law import (
    TorqueFit,
    fit_torque_limit,
    speed_limits_rad_s,
    time_parameterise_torque,
)

#: Ours may be this much slower than TOPP-RA's optimum, as a fraction of its motion time.
SLOWER_AT_MOST = 0.02
#: ... and this much faster (TOPP-RA's grid is not exact either); a larger gap would mean
#: that ours breaks a constraint.
FASTER_AT_MOST = 0.005
GRID_POINTS = 5001
#: A path that turns by more than this between two of its segments has a corner there [deg].
CORNER_DEG = 2.0


def torque_coefficients(
    drive: Drive, arm: Arm, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """a = M(q) q' and b = M(q) q'' + C(q, q') q' of the 2R arm with rotor inertias, no
    friction, shape (N, 2) each [N m per cm/s^2, N m per cm^2/s^2]."""
    (link1, link2), (shoulder, elbow) = drive.links, drive.joints
    l1 = arm.link_lengths[0] / 100.0
    m2, c2 = link2.mass_kg, link2.com_m
    cos2, sin2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    m11 = (
        link1.inertia_kgm2 + link1.mass_kg * link1.com_m**2 + link2.inertia_kgm2
        + m2 * (l1**2 + c2**2 + 2.0 * l1 * c2 * cos2) + shoulder.reflected_inertia_kgm2
    )  # fmt: skip
    m12 = link2.inertia_kgm2 + m2 * (c2**2 + l1 * c2 * cos2)
    m22 = link2.inertia_kgm2 + m2 * c2**2 + elbow.reflected_inertia_kgm2
    h = m2 * l1 * c2 * sin2
    a = np.stack([m11 * dq[:, 0] + m12 * dq[:, 1], m12 * dq[:, 0] + m22 * dq[:, 1]], axis=1)
    b = np.stack(
        [
            m11 * ddq[:, 0] + m12 * ddq[:, 1] - h * (2.0 * dq[:, 0] * dq[:, 1] + dq[:, 1] ** 2),
            m12 * ddq[:, 0] + m22 * ddq[:, 1] + h * dq[:, 0] ** 2,
        ],
        axis=1,
    )
    return a, b


class TorqueLineConstraint(constraint.LinearConstraint):
    """Each joint's torque against its limit line, in TOPP-RA's canonical form
    ``a u + b x + c = v, F v <= g`` with v the four rows and F the identity."""

    def __init__(self, drive: Drive, arm: Arm, fits: tuple[TorqueFit, TorqueFit]) -> None:
        super().__init__()
        self.drive, self.arm, self.fits = drive, arm, fits
        self.dof = 2

    def compute_constraint_params(self, path, gridpoints):
        q, dq, ddq = path(gridpoints), path(gridpoints, 1), path(gridpoints, 2)
        a_j, b_j = torque_coefficients(self.drive, self.arm, q, dq, ddq)
        beta = np.array([f.beta_nms2 for f in self.fits])
        alpha = np.array([f.alpha_nm for f in self.fits])
        speed = beta * dq * dq
        a = np.stack([a_j[:, 0], -a_j[:, 0], a_j[:, 1], -a_j[:, 1]], axis=1)
        b = np.stack(
            [
                b_j[:, 0] + speed[:, 0],
                speed[:, 0] - b_j[:, 0],
                b_j[:, 1] + speed[:, 1],
                speed[:, 1] - b_j[:, 1],
            ],
            axis=1,
        )
        n = len(gridpoints)
        f = np.tile(np.eye(4), (n, 1, 1))
        g = np.tile(np.repeat(alpha, 2), (n, 1))
        return a, b, np.zeros_like(a), f, g, None, None


def corners(xy: np.ndarray) -> list[int]:
    """The samples where the path's heading jumps by more than CORNER_DEG."""
    d = np.diff(xy, axis=0)
    turn = np.abs(np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))))
    return (np.flatnonzero(turn > math.radians(CORNER_DEG)) + 1).tolist()


def toppra_motion_time(scenario: Scenario, q: np.ndarray, xy: np.ndarray) -> float:
    """TOPP-RA's motion time of the path under the torque law's constraints [s]."""
    drive, arm = scenario.drive, scenario.arm
    assert drive is not None
    v = speed_limits_rad_s(arm, drive)
    fits = (
        fit_torque_limit(drive.joints[0], drive.safety_factor, float(v[0])),
        fit_torque_limit(drive.joints[1], drive.safety_factor, float(v[1])),
    )
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    bounds = [0, *corners(xy), s.size - 1]
    total = 0.0
    for lo, hi in itertools.pairwise(bounds):
        length = s[hi] - s[lo]
        problem = algorithm.TOPPRA(
            [
                constraint.JointVelocityConstraint(np.column_stack([-v, v])),
                TorqueLineConstraint(drive, arm, fits),
            ],
            toppra.SplineInterpolator(s[lo : hi + 1] - s[lo], q[lo : hi + 1]),
            gridpoints=np.linspace(0.0, length, max(round(GRID_POINTS * length / s[-1]), 101)),
            parametrizer="ParametrizeConstAccel",
        )
        piece = problem.compute_trajectory(0.0, 0.0)
        assert piece is not None, f"TOPP-RA found the piece from sample {lo} to {hi} infeasible"
        total += piece.duration
    return total


@pytest.fixture(scope="module")
def paths(case1: Scenario, case2: Scenario) -> dict[str, tuple[Scenario, np.ndarray, np.ndarray]]:
    """``CASE_PLANNER`` to (scenario, checked joint path, tip path)."""
    out = {}
    for scenario in (case1, case2):
        for planner in ("bezier", "nurbs"):
            run = plan_scenario(scenario, planner)
            out[f"{scenario.name}_{planner}"] = (scenario, run.plan.check.q, run.plan.path.xy)
    return out


@pytest.mark.parametrize("masses", [1.0, 20.0, 200.0])
@pytest.mark.parametrize("case", ["case1", "case2"])
@pytest.mark.parametrize("planner", ["bezier", "nurbs"])
def test_motion_time_is_within_2_percent_of_topp_ra(
    paths, case: str, planner: str, masses: float
) -> None:
    scenario, q, xy = paths[f"{case}_{planner}"]
    assert scenario.drive is not None
    links = tuple(
        dataclasses.replace(
            link, mass_kg=link.mass_kg * masses, inertia_kgm2=link.inertia_kgm2 * masses
        )
        for link in scenario.drive.links
    )
    scenario = dataclasses.replace(scenario, drive=dataclasses.replace(scenario.drive, links=links))
    assert scenario.drive is not None
    timed = time_parameterise_torque(scenario.arm, scenario.drive, q, xy)
    reference = toppra_motion_time(scenario, q, xy)
    ours = float(timed.time_s[-1])
    before_slow_down = ours / timed.slow_down
    what = (
        f"{ours:.4f} s ({before_slow_down:.4f} s before the slow-down) against TOPP-RA's "
        f"{reference:.4f} s"
    )
    assert before_slow_down / reference >= 1.0 - FASTER_AT_MOST, what
    assert ours / reference <= 1.0 + SLOWER_AT_MOST, what

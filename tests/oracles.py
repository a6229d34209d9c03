"""Independent oracles for the tests: plain loops, geomdl and scipy, none of the harness's maths.

Each one recomputes a quantity the harness computes, by another route, so that a test
compares two computations instead of the code with itself.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from geomdl import NURBS
from scipy.integrate import quad

from harness.scenario import Scenario
from harness.workspace import PointClass


def geomdl_curve(
    points: Sequence[Sequence[float]],
    weights: Sequence[float],
    degree: int,
    knots: Sequence[float],
) -> tuple[NURBS.Curve, float, float]:
    """geomdl's NURBS curve of the inputs, its knot vector normalised to [0, 1].

    Returns:
        (curve, lo, hi): the curve and the first and last knot of ``knots``, so that a
        parameter u of ours is (u - lo) / (hi - lo) of geomdl's.
    """
    lo, hi = float(knots[0]), float(knots[-1])
    curve = NURBS.Curve()
    curve.degree = degree
    curve.ctrlpts = [[float(c) for c in p] for p in points]
    curve.weights = [float(w) for w in weights]
    curve.knotvector = [(float(k) - lo) / (hi - lo) for k in knots]
    return curve, lo, hi


def geomdl_arc_length(curve: NURBS.Curve, start: float = 0.0, stop: float = 1.0) -> float:
    """Arc length of a geomdl curve between two of its parameters [its units].

    scipy's adaptive quadrature of |C'(u)| from geomdl's derivatives, one knot span at a time
    because the speed has kinks at the knots.
    """
    knots = sorted({start, stop, *(k for k in curve.knotvector if start < k < stop)})

    def speed(u: float) -> float:
        d = curve.derivatives(u, 1)[1]
        return math.hypot(d[0], d[1])

    total = 0.0
    for a, b in itertools.pairwise(knots):
        value, _ = quad(speed, a, b, epsabs=1e-12, epsrel=1e-12, limit=200)
        total += value
    return total


def scenario_arc_length(scenario_file: Path, planner: str) -> float:
    """Arc length [cm] of a ``[planners.NAME]`` curve, read with tomllib, by geomdl and scipy.

    Knows the ``bezier`` kind (degree = points - 1) and the ``nurbs`` kind with an explicit
    ``knot_vector``; the harness's loader and curve code are not used.
    """
    with scenario_file.open("rb") as fh:
        table = tomllib.load(fh)["planners"][planner]
    points = table["control_points"]
    if table["kind"] == "bezier":
        degree = len(points) - 1
        knots = [0.0] * (degree + 1) + [1.0] * (degree + 1)
    else:
        assert table["kind"] == "nurbs", table["kind"]
        degree = int(table["order"]) - 1
        knots = table["knot_vector"]
    curve, _, _ = geomdl_curve(points, table["weights"], degree, knots)
    return geomdl_arc_length(curve)


def fk_loop(link_lengths: Sequence[float], q: np.ndarray) -> np.ndarray:
    """Tip positions of joint angles, shape (N, 2) [rad] to (N, 2) [cm], one pose at a time.

    The paper's Eq. (1)-(2), written out with ``math`` per sample.
    """
    l1, l2 = link_lengths
    out = []
    for t1, t2 in np.asarray(q, dtype=float):
        out.append(
            (l1 * math.cos(t1) + l2 * math.cos(t1 + t2), l1 * math.sin(t1) + l2 * math.sin(t1 + t2))
        )
    return np.array(out)


def classify_loop(scenario: Scenario, x: float, y: float) -> tuple[int, int]:
    """Class and nearest obstacle of one point, elbow-up, circles only, by plain loops.

    Returns:
        (class, obstacle): a :class:`PointClass` value, and the 0-based index of the obstacle
        nearest to the arm where collision was checked (else -1).
    """
    arm = scenario.arm
    l1, l2 = arm.link_lengths
    r = math.hypot(x, y)
    if r > l1 + l2 + 1e-9:
        return PointClass.OUT_OF_REACH, -1
    if r < abs(l1 - l2) - 1e-9:
        return PointClass.INNER_ZONE, -1
    cos_a = min(max((l1 * l1 + l2 * l2 - r * r) / (2 * l1 * l2), -1.0), 1.0)
    t2 = math.acos(cos_a) - math.pi
    t1 = math.atan2(y, x) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    lo1, hi1 = arm.shoulder_limits
    lo2, hi2 = arm.elbow_limits
    if not (lo1 <= t1 <= hi1 and lo2 <= t2 <= hi2):
        return PointClass.JOINT_LIMITS, -1
    elbow = (l1 * math.cos(t1), l1 * math.sin(t1))
    best, best_j = math.inf, -1
    for j, ob in enumerate(scenario.obstacles):
        assert ob.shape == "circle", "this oracle knows circles only"
        for a, b in (((0.0, 0.0), elbow), (elbow, (x, y))):
            dx, dy = b[0] - a[0], b[1] - a[1]
            px, py = ob.center
            t = ((px - a[0]) * dx + (py - a[1]) * dy) / (dx * dx + dy * dy)
            t = min(max(t, 0.0), 1.0)
            d = math.hypot(px - a[0] - t * dx, py - a[1] - t * dy) - ob.radius - arm.link_radius
            if d < best:
                best, best_j = d, j
    if best <= 0.0:
        return PointClass.COLLISION, best_j
    return PointClass.ACCEPTABLE, best_j

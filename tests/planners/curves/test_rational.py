"""The rational curve core against geomdl, the paper's formulas as plain loops, and calculus."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.core.errors import FieldError
from planners.curves._rational import (
    RationalCurve,
    bezier_knots,
    open_uniform_knots,
    periodic_uniform_knots,
)
from tests.oracles import geomdl_arc_length, geomdl_curve

POINTS = np.array([[49.0, 2.0], [29.0, 6.0], [23.0, 23.0], [3.0, 31.0], [1.0, 45.0]])
WEIGHTS = np.array([1.0, 1.5, 1.0, 1.0, 1.0])
KNOT_VECTORS = {
    "figure-4b": (0, 0, 0, 1, 1, 3, 3, 3),
    "open-uniform": open_uniform_knots(5, 3),
    "periodic-uniform": periodic_uniform_knots(5, 3),
    "periodic-non-uniform": (0, 1, 1, 2, 3, 4, 5, 5),
}


def _bernstein_loop(t: float, points, weights) -> tuple[float, float]:
    """Paper Eq. (11)-(14) term by term."""
    n = len(points) - 1
    num_x = num_y = den = 0.0
    for i in range(n + 1):
        b = math.comb(n, i) * (1 - t) ** (n - i) * t**i
        num_x += weights[i] * b * points[i][0]
        num_y += weights[i] * b * points[i][1]
        den += weights[i] * b
    return num_x / den, num_y / den


def _cox_de_boor(i: int, k: int, t: float, knots) -> float:
    """Paper Eq. (18), order k, with 0/0 = 0 and the last span closed on the right."""
    if k == 1:
        lo, hi = knots[i], knots[i + 1]
        if lo <= t < hi:
            return 1.0
        last = max(j for j in range(len(knots) - 1) if knots[j] < knots[j + 1])
        return 1.0 if (t == hi and i == last) else 0.0
    out = 0.0
    if knots[i + k - 1] > knots[i]:
        out += (t - knots[i]) / (knots[i + k - 1] - knots[i]) * _cox_de_boor(i, k - 1, t, knots)
    if knots[i + k] > knots[i + 1]:
        out += (
            (knots[i + k] - t)
            / (knots[i + k] - knots[i + 1])
            * _cox_de_boor(i + 1, k - 1, t, knots)
        )
    return out


@pytest.mark.parametrize("name", sorted(KNOT_VECTORS))
def test_nurbs_matches_geomdl(name: str) -> None:
    knots = np.asarray(KNOT_VECTORS[name], dtype=float)
    curve = RationalCurve(POINTS, WEIGHTS, 2, knots)
    ref, lo, hi = geomdl_curve(POINTS, WEIGHTS, 2, knots)
    a, b = curve.domain
    u = np.linspace(a, b, 97)
    want = np.array([ref.evaluate_single((x - lo) / (hi - lo)) for x in u])
    np.testing.assert_allclose(curve.evaluate(u), want, atol=1e-9)
    # geomdl's derivative is per unit of its normalised parameter.
    d_want = np.array([ref.derivatives((x - lo) / (hi - lo), 1)[1] for x in u[1:-1]])
    np.testing.assert_allclose(curve.derivative(u[1:-1]) * (hi - lo), d_want, atol=1e-7)


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 6])
def test_rational_bezier_matches_the_bernstein_formula_and_geomdl(degree: int) -> None:
    rng = np.random.default_rng(degree)
    points = rng.uniform(-20, 20, (degree + 1, 2))
    weights = rng.uniform(0.2, 3.0, degree + 1)
    curve = RationalCurve(points, weights, degree, np.array(bezier_knots(degree)))
    t = np.linspace(0.0, 1.0, 51)
    loop = np.array([_bernstein_loop(x, points, weights) for x in t])
    np.testing.assert_allclose(curve.evaluate(t), loop, atol=1e-10)
    ref, _, _ = geomdl_curve(points, weights, degree, bezier_knots(degree))
    np.testing.assert_allclose(curve.evaluate(t), ref.evaluate_list(list(t)), atol=1e-9)


@pytest.mark.parametrize("name", sorted(KNOT_VECTORS))
def test_basis_is_cox_de_boor_weighted_and_sums_to_one(name: str) -> None:
    knots = KNOT_VECTORS[name]
    curve = RationalCurve(POINTS, WEIGHTS, 2, np.asarray(knots, dtype=float))
    a, b = curve.domain
    u = np.linspace(a, b, 41)
    basis = curve.basis(u)
    np.testing.assert_allclose(basis.sum(axis=1), 1.0, atol=1e-12)
    for row, x in zip(basis, u, strict=True):
        n = np.array([_cox_de_boor(i, 3, float(x), knots) for i in range(5)])
        np.testing.assert_allclose(row, WEIGHTS * n / (WEIGHTS * n).sum(), atol=1e-12)


@pytest.mark.parametrize("knots", [bezier_knots(4), open_uniform_knots(5, 3)])
def test_clamped_curves_interpolate_their_end_points(knots) -> None:
    degree = len(knots) - 5 - 1
    curve = RationalCurve(POINTS, WEIGHTS, degree, np.asarray(knots, dtype=float))
    ends = curve.evaluate(np.array(curve.domain))
    np.testing.assert_allclose(ends, POINTS[[0, -1]], atol=1e-12)


def test_derivative_equals_central_finite_difference() -> None:
    curve = RationalCurve(POINTS, WEIGHTS, 2, np.asarray(open_uniform_knots(5, 3), dtype=float))
    u = np.linspace(0.05, 2.95, 60)
    u = u[np.abs(u - np.round(u)) > 1e-3]  # stay off the knots, where C' has kinks in C''
    h = 1e-6
    fd = (curve.evaluate(u + h) - curve.evaluate(u - h)) / (2 * h)
    np.testing.assert_allclose(curve.derivative(u), fd, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("name", ["bezier", *sorted(KNOT_VECTORS)])
def test_arc_length_equals_geomdl_and_scipy_quadrature(name: str) -> None:
    degree, knots = (4, bezier_knots(4)) if name == "bezier" else (2, KNOT_VECTORS[name])
    curve = RationalCurve(POINTS, WEIGHTS, degree, np.asarray(knots, dtype=float))
    ref, lo, hi = geomdl_curve(POINTS, WEIGHTS, degree, knots)
    a, b = curve.domain  # inside the knot range for an unclamped knot vector
    want = geomdl_arc_length(ref, (a - lo) / (hi - lo), (b - lo) / (hi - lo))
    assert want > 40.0
    assert curve.arc_length() == pytest.approx(want, abs=1e-8)


def test_weight_pulls_the_curve_towards_its_point() -> None:
    distances = []
    for w in (0.0, 0.5, 1.0, 2.0, 5.0):
        weights = WEIGHTS.copy()
        weights[2] = w
        curve = RationalCurve(POINTS, weights, 2, np.asarray(open_uniform_knots(5, 3), float))
        xy = curve.evaluate(np.linspace(0, 3, 3001))
        distances.append(float(np.min(np.hypot(*(xy - POINTS[2]).T))))
    assert distances == sorted(distances, reverse=True)
    assert distances[-1] < 1.0 < distances[0]


@pytest.mark.parametrize(
    ("weights", "degree", "knots", "field", "text"),
    [
        ([1, -1, 1, 1, 1], 2, open_uniform_knots(5, 3), "weights", "negative"),
        ([0, 0, 0, 0, 0], 2, open_uniform_knots(5, 3), "weights", "all be zero"),
        ([0, 1, 1, 1, 1], 2, open_uniform_knots(5, 3), "weights", "undefined"),
        ([1, 1, 1, 1], 2, open_uniform_knots(5, 3), "weights", "one weight per"),
        ([1, 1, 1, 1, 1], 2, (0, 0, 0, 1, 3, 3, 3), "knot_vector", "needs"),
        ([1, 1, 1, 1, 1], 2, (0, 0, 0, 2, 1, 3, 3, 3), "knot_vector", "decrease"),
        ([1, 1, 1, 1, 1], 1, (0, 0, 1, 1, 2, 3, 3), "knot_vector", "breaks the curve"),
        ([1, 1, 1, 1, 1], 5, bezier_knots(5), "degree", "at least 6 control points"),
    ],
)
def test_invalid_inputs_name_their_field(weights, degree, knots, field: str, text: str) -> None:
    with pytest.raises(FieldError, match=text) as err:
        RationalCurve(POINTS, np.array(weights, float), degree, np.asarray(knots, float))
    assert err.value.field == field

"""The numpy rational curve core against scipy's B-spline and adaptive quadrature.

scipy is only the oracle here: the core evaluates its basis by the Cox-de Boor recursion and
integrates with Gauss-Legendre rules, while scipy's ``BSpline`` (compiled de Boor) and
``quad`` (adaptive Gauss-Kronrod) compute the same quantities by their own code.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import BSpline

from harness.core.errors import FieldError
from planners.curves._rational import (
    BLOCK,
    RationalCurve,
    bezier_knots,
    open_uniform_knots,
    periodic_uniform_knots,
)

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
KINDS = ("bezier", "open-uniform", "periodic-uniform", "clamped-random", "unclamped-random")
RTOL = 1e-12


class ScipyCurve:
    """The same rational B-spline through scipy: homogeneous ``BSpline`` and its derivative."""

    def __init__(self, points, weights, degree: int, knots) -> None:
        points, weights, knots = (np.asarray(a, dtype=float) for a in (points, weights, knots))
        self.degree, self.knots, self.weights = degree, knots, weights
        self.lo, self.hi = float(knots[degree]), float(knots[len(points)])
        h = np.column_stack([points * weights[:, None], weights])
        self.spline = BSpline(knots, h, degree, extrapolate=False)
        self.dspline = self.spline.derivative()
        self.unit = BSpline(knots, np.eye(len(points)), degree, extrapolate=False)

    def evaluate(self, u):
        h = self.spline(np.clip(u, self.lo, self.hi))
        return h[:, :2] / h[:, 2:3]

    def derivative(self, u):
        u = np.clip(u, self.lo, self.hi)
        h, dh = self.spline(u), self.dspline(u)
        c = h[:, :2] / h[:, 2:3]
        return (dh[:, :2] - c * dh[:, 2:3]) / h[:, 2:3]

    def basis(self, u):
        wn = self.unit(np.clip(u, self.lo, self.hi)) * self.weights
        return wn / wn.sum(axis=1, keepdims=True)

    def arc_length(self) -> float:
        breaks = np.unique(self.knots[(self.knots >= self.lo) & (self.knots <= self.hi)])

        def speed(x: float) -> float:
            return float(np.linalg.norm(self.derivative(np.array([x]))[0]))

        return sum(
            quad(speed, a, b, epsabs=1e-13, epsrel=1e-13, limit=400)[0]
            for a, b in itertools.pairwise(breaks)
        )


def _random_knots(rng: np.random.Generator, kind: str, degree: int) -> tuple[int, np.ndarray]:
    """A control point count and a knot vector of ``kind`` for ``degree``."""
    order = degree + 1
    n = order if kind == "bezier" else order + int(rng.integers(1, 6))
    if kind == "bezier":
        return n, np.array(bezier_knots(degree))
    if kind == "open-uniform":
        return n, np.array(open_uniform_knots(n, order))
    if kind == "periodic-uniform":
        return n, np.array(periodic_uniform_knots(n, order))
    lo, width = rng.uniform(-3.0, 3.0), rng.uniform(0.5, 6.0)
    if kind == "clamped-random":
        m = n - order
        while True:  # interior knots on a coarse grid, so that some repeat, at most p times
            inner = np.sort(rng.integers(1, m + 4, m)) / (m + 4.0)
            if np.unique(inner, return_counts=True)[1].max() <= degree:
                break
        unit = np.concatenate([np.zeros(order), inner, np.ones(order)])
    else:
        unit = np.sort(rng.uniform(0.0, 1.0, n + order))
    return n, lo + width * unit


def _random_curve(seed: int, kind: str, degree: int) -> tuple[RationalCurve, ScipyCurve]:
    rng = np.random.default_rng([seed, degree, KINDS.index(kind)])
    n, knots = _random_knots(rng, kind, degree)
    points = rng.uniform(-50.0, 50.0, (n, 2))
    weights = rng.uniform(0.05, 20.0, n)
    return RationalCurve(points, weights, degree, knots), ScipyCurve(points, weights, degree, knots)


def _parameters(curve: RationalCurve, rng: np.random.Generator, count: int) -> np.ndarray:
    """Random parameters in the domain, its ends, every knot, and values outside (clipped)."""
    lo, hi = curve.domain
    outside = [lo - 1.0, lo - 1e-9, hi + 1e-9, hi + 1.0]
    return np.concatenate([rng.uniform(lo, hi, count), [lo, hi], curve.knots, outside])


def _assert_close(got: np.ndarray, want: np.ndarray) -> None:
    """Equal to RTOL relative to the largest value, so components near 0 are not singled out."""
    assert got.shape == want.shape
    assert np.all(np.isfinite(want))
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * float(np.abs(want).max()))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("degree", range(1, 8))
def test_evaluate_derivative_and_basis_equal_scipy(degree: int, kind: str) -> None:
    for seed in range(4):
        curve, ref = _random_curve(seed, kind, degree)
        u = _parameters(curve, np.random.default_rng(seed), 200)
        _assert_close(curve.evaluate(u), ref.evaluate(u))
        _assert_close(curve.derivative(u), ref.derivative(u))
        _assert_close(curve.basis(u), ref.basis(u))


@pytest.mark.parametrize("kind", ["clamped-random", "periodic-uniform"])
def test_many_parameters_equal_scipy_in_any_order(kind: str) -> None:
    curve, ref = _random_curve(7, kind, 3)
    rng = np.random.default_rng(7)
    u = rng.permutation(_parameters(curve, rng, 3 * BLOCK))
    _assert_close(curve.evaluate(u), ref.evaluate(u))
    _assert_close(curve.derivative(u), ref.derivative(u))
    _assert_close(curve.basis(u), ref.basis(u))
    assert curve.evaluate(u[:0]).shape == (0, 2)
    assert curve.derivative(u[:0]).shape == (0, 2)


def test_a_basis_function_with_an_empty_support_is_ignored() -> None:
    """Knots 0 0 0 0 1 2 2 2 at degree 2: N_0 spans [0, 0], so the curve is the one on the
    last four points with knots 0 0 0 1 2 2 2 (scipy cannot differentiate the first form)."""
    rng = np.random.default_rng(3)
    points, weights = rng.uniform(-10.0, 10.0, (5, 2)), rng.uniform(0.5, 2.0, 5)
    curve = RationalCurve(points, weights, 2, np.array([0.0, 0, 0, 0, 1, 2, 2, 2]))
    ref = ScipyCurve(points[1:], weights[1:], 2, [0.0, 0, 0, 1, 2, 2, 2])
    u = np.linspace(-0.5, 2.5, 61)
    _assert_close(curve.evaluate(u), ref.evaluate(u))
    _assert_close(curve.derivative(u), ref.derivative(u))
    assert curve.arc_length() == pytest.approx(ref.arc_length(), rel=1e-9)


@pytest.mark.parametrize("knots", [(0, 0, 0, 1, 3, 3, 3, 3), (0, 1, 2, 3, 3, 3, 4, 5)])
def test_an_empty_last_span_leaves_the_end_undefined_as_in_scipy(knots) -> None:
    """t_{n-1} = t_n: at u = t_n every basis function is 0 (Eq. 18 with 0/0 = 0 on the last
    span, which is how scipy evaluates it too), so the curve is rejected there."""
    knots = np.array(knots, dtype=float)
    unit = BSpline(knots, np.eye(5), 2, extrapolate=False)(np.array([knots[5]]))
    assert np.all(unit == 0.0)
    with pytest.raises(FieldError, match="undefined at parameter 3") as err:
        RationalCurve(np.arange(10.0).reshape(5, 2), np.ones(5), 2, knots)
    assert err.value.field == "weights"


def _paper_curves() -> list[tuple[str, str]]:
    return [
        (case, name) for case in ("case1", "case2") for name in ("bezier", "nurbs", "nurbs_uniform")
    ]


@pytest.mark.parametrize(("case", "name"), _paper_curves())
def test_paper_arc_lengths_equal_scipy_quadrature(case: str, name: str) -> None:
    with (SCENARIOS / f"{case}.toml").open("rb") as fh:
        table = tomllib.load(fh)["planners"][name]
    points, weights = table["control_points"], table["weights"]
    if table["kind"] == "bezier":
        degree, knots = len(points) - 1, bezier_knots(len(points) - 1)
    else:
        degree, knots = int(table["order"]) - 1, table["knot_vector"]
    curve = RationalCurve(np.array(points), np.array(weights), degree, np.array(knots))
    want = ScipyCurve(points, weights, degree, knots).arc_length()
    assert want > 60.0
    assert curve.arc_length() == pytest.approx(want, rel=1e-9, abs=0.0)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("degree", [1, 2, 3, 5, 7])
def test_random_arc_lengths_equal_scipy_quadrature(degree: int, kind: str) -> None:
    curve, ref = _random_curve(11, kind, degree)
    assert curve.arc_length() == pytest.approx(ref.arc_length(), rel=1e-9, abs=0.0)


def test_arc_length_through_a_cusp_equals_the_closed_form() -> None:
    """(s^2, s^3), s = 3t - 1 on t in [0, 1], as a cubic Bezier: the speed is 0 at t = 1/3,
    off every halving point, and the length is the integral of |s| sqrt(4 + 9 s^2)."""
    t = np.array([0.0, 0.3, 0.7, 1.0])
    s = 3.0 * t - 1.0
    knots = np.array(bezier_knots(3))
    unit = BSpline(knots, np.eye(4), 3)(t)
    points = np.linalg.solve(unit, np.column_stack([s**2, s**3]))
    curve = RationalCurve(points, np.ones(4), 3, knots)
    np.testing.assert_allclose(curve.evaluate(t), np.column_stack([s**2, s**3]), atol=1e-12)
    exact = (13.0**1.5 - 8.0 + 40.0**1.5 - 8.0) / 27.0
    assert curve.arc_length() == pytest.approx(exact, rel=1e-11)


def test_a_curve_that_stays_in_one_place_has_length_zero() -> None:
    curve = RationalCurve(np.full((4, 2), 3.0), np.ones(4), 2, np.array(open_uniform_knots(4, 3)))
    assert curve.arc_length() == 0.0
    assert math.isfinite(float(np.abs(curve.derivative(np.linspace(0, 2, 9))).max()))

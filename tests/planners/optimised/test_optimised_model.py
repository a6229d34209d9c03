"""The optimised curve's maths: derivatives against finite differences, length against
scipy's quadrature, the least-squares fit against scipy.optimize.least_squares."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.optimize import least_squares

from planners.curves._rational import RationalCurve
from planners.optimised._model import CurveModel

START, GOAL = (49.0, 2.0), (1.0, 45.0)


def _random_theta(model: CurveModel, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = np.linspace(START, GOAL, model.n_points) + rng.normal(0.0, 3.0, (model.n_points, 2))
    w = np.ones(model.n_points)
    w[1:-1] = rng.uniform(0.4, 2.5, model.n_points - 2)
    pts[0], pts[-1] = START, GOAL
    return model.pack(pts, w)


MODELS = {
    "bezier4": CurveModel.bezier(START, GOAL, 4),
    "bezier7": CurveModel.bezier(START, GOAL, 7),
    "nurbs3x6": CurveModel.nurbs(START, GOAL, 3, 6),
    "nurbs4x9": CurveModel.nurbs(START, GOAL, 4, 9),
}


@pytest.mark.parametrize("name", MODELS)
def test_points_and_tangents_match_the_rational_curve(name: str) -> None:
    model = MODELS[name]
    theta = _random_theta(model, 1)
    curve = model.curve(theta)
    u = np.linspace(*model.domain, 41)
    jets = model.jets(theta, model.basis(u))
    np.testing.assert_allclose(jets.point, curve.evaluate(u), atol=1e-10)
    np.testing.assert_allclose(jets.tangent, curve.derivative(u), atol=1e-9)


@pytest.mark.parametrize("name", MODELS)
def test_parameter_derivatives_equal_finite_differences(name: str) -> None:
    model = MODELS[name]
    theta = _random_theta(model, 2)
    u = np.linspace(*model.domain, 29)
    basis = model.basis(u)
    jets = model.jets(theta, basis)
    eps = 1e-6
    for d in range(theta.size):
        step = np.zeros_like(theta)
        step[d] = eps
        # Through RationalCurve (scipy's BSpline on homogeneous points), not the jets code.
        hi, lo = model.curve(theta + step), model.curve(theta - step)
        fd_point = (hi.evaluate(u) - lo.evaluate(u)) / (2 * eps)
        fd_tangent = (hi.derivative(u) - lo.derivative(u)) / (2 * eps)
        np.testing.assert_allclose(jets.d_point[:, :, d], fd_point, atol=1e-6)
        np.testing.assert_allclose(jets.d_tangent[:, :, d], fd_tangent, atol=1e-5)


@pytest.mark.parametrize("name", MODELS)
def test_length_and_its_gradient(name: str) -> None:
    model = MODELS[name]
    theta = _random_theta(model, 3)
    basis = model.basis(model.quadrature.u)
    length, grad = model.length_and_gradient(theta, basis)
    # Oracle: adaptive quadrature of |C'| (scipy.integrate.quad), span by span.
    assert length == pytest.approx(model.curve(theta).arc_length(), rel=1e-6)
    assert model.length(theta, basis) == pytest.approx(length, rel=1e-12)
    eps = 1e-6
    fd = np.array(
        [
            (model.curve(theta + eps * e).arc_length() - model.curve(theta - eps * e).arc_length())
            / (2 * eps)
            for e in np.eye(theta.size)
        ]
    )
    np.testing.assert_allclose(grad, fd, atol=2e-5)


def test_fit_reproduces_a_straight_line_exactly() -> None:
    """Linear precision: a uniformly run segment is the B-spline on the Greville abscissae."""
    model = MODELS["nurbs4x9"]
    theta = model.fit(np.linspace(START, GOAL, 3))
    points, weights = model.unpack(theta)
    p, t = model.degree, model.knots
    greville = np.array([t[i + 1 : i + p + 1].mean() for i in range(model.n_points)])
    lo, hi = model.domain
    expected = np.asarray(START) + np.outer((greville - lo) / (hi - lo), np.subtract(GOAL, START))
    np.testing.assert_allclose(points, expected, atol=1e-9)
    np.testing.assert_array_equal(weights, 1.0)


@pytest.mark.parametrize("name", ["bezier7", "nurbs3x6"])
def test_fit_equals_scipy_least_squares(name: str) -> None:
    model = MODELS[name]
    # A known curve as the path to fit, densely sampled.
    truth = model.curve(_random_theta(model, 4))
    xy = truth.evaluate(np.linspace(*model.domain, 400))
    theta = model.fit(xy)
    # The same objective, built here: points placed by arc length, ends fixed, weights 1.
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    s_fit = np.linspace(0.0, s[-1], 20 * model.n_points)
    target = np.column_stack([np.interp(s_fit, s, xy[:, 0]), np.interp(s_fit, s, xy[:, 1])])
    lo, hi = model.domain
    u = lo + (hi - lo) * s_fit / s[-1]

    def residual(inner: np.ndarray) -> np.ndarray:
        ctrl = np.vstack([START, inner.reshape(-1, 2), GOAL])
        return (BSpline(model.knots, ctrl, model.degree)(u) - target).ravel()

    x0 = np.linspace(START, GOAL, model.n_points)[1:-1].ravel()
    ref = least_squares(residual, x0, xtol=1e-14, ftol=1e-14, gtol=1e-14).x
    np.testing.assert_allclose(theta[: ref.size], ref, atol=1e-6)
    np.testing.assert_array_equal(theta[ref.size :], 1.0)
    # The fitted curve runs close to the curve it fits (distance to the nearest sample).
    fitted = model.curve(theta).evaluate(np.linspace(*model.domain, 400))
    gap = np.hypot(*(fitted[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    assert gap.max() < 1.0


def test_pack_and_unpack_round_trip() -> None:
    model = MODELS["bezier4"]
    theta = _random_theta(model, 5)
    points, weights = model.unpack(theta)
    assert tuple(points[0]) == START and tuple(points[-1]) == GOAL
    assert weights[0] == weights[-1] == 1.0
    np.testing.assert_array_equal(model.pack(points, weights), theta)
    assert isinstance(model.curve(theta), RationalCurve)


@pytest.mark.parametrize("name", MODELS)
def test_points_equal_geomdl(name: str) -> None:
    """An independent NURBS library evaluates the same curve (weights included)."""
    from tests.oracles import geomdl_curve

    model = MODELS[name]
    theta = _random_theta(model, 6)
    points, weights = model.unpack(theta)
    curve, lo, hi = geomdl_curve(points, weights, model.degree, model.knots)
    u = np.linspace(*model.domain, 23)
    expected = np.array(curve.evaluate_list(list((u - lo) / (hi - lo))))
    np.testing.assert_allclose(model.jets(theta, model.basis(u)).point, expected, atol=1e-9)

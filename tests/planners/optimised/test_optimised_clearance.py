"""Clearance constraints and the whole-curve certificate, against the harness's own checks."""

from __future__ import annotations

import numpy as np
import pytest

from harness.core.collision import clearance
from harness.core.kinematics import inverse_kinematics
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points
from planners.optimised._clearance import certify_curve, tangent_bounds, tip_constraints
from planners.optimised._model import CurveModel
from tests.conftest import SCENARIOS

TABLE2_POINTS = np.array([[49.0, 2.0], [29.0, 6.0], [23.0, 23.0], [3.0, 31.0], [1.0, 45.0]])
TABLE2_WEIGHTS = np.array([1.0, 1.5, 1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def shapes() -> Scenario:
    return load_scenario(SCENARIOS / "shapes.toml")


def _table2(scenario: Scenario) -> tuple[CurveModel, np.ndarray]:
    model = CurveModel.bezier(scenario.start, scenario.goal, 4)
    return model, model.pack(TABLE2_POINTS, TABLE2_WEIGHTS)


def _tips(scenario: Scenario) -> np.ndarray:
    model, theta = _table2(scenario)
    return model.curve(theta).evaluate(np.linspace(0.0, 1.0, 60))


@pytest.mark.parametrize("name", ["case1", "shapes"])
def test_obstacle_columns_equal_the_harness_clearance(name: str, case1: Scenario, shapes) -> None:
    scenario = case1 if name == "case1" else shapes
    xy = _tips(scenario)
    tc = tip_constraints(scenario.arm, scenario.obstacles, xy, 0.25)
    q = inverse_kinematics(scenario.arm, xy)
    expected = clearance(scenario.arm, scenario.obstacles, q) - 0.25
    np.testing.assert_allclose(tc.values[:, : len(scenario.obstacles)], expected, atol=1e-9)
    (lo1, hi1), (lo2, hi2) = scenario.arm.shoulder_limits, scenario.arm.elbow_limits
    margins = np.stack([q[:, 0] - lo1, hi1 - q[:, 0], q[:, 1] - lo2, hi2 - q[:, 1]], axis=1)
    np.testing.assert_allclose(tc.values[:, -5:-1] / scenario.arm.link_lengths[0], margins)


@pytest.mark.parametrize("name", ["case1", "case2", "shapes"])
def test_constraint_gradients_equal_finite_differences(
    name: str, case1: Scenario, case2: Scenario, shapes
) -> None:
    scenario = {"case1": case1, "case2": case2, "shapes": shapes}[name]
    xy = _tips(scenario)
    tc = tip_constraints(scenario.arm, scenario.obstacles, xy, 0.0)
    eps = 1e-6
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = eps
        hi = tip_constraints(scenario.arm, scenario.obstacles, xy + step, 0.0, gradient=False)
        lo = tip_constraints(scenario.arm, scenario.obstacles, xy - step, 0.0, gradient=False)
        fd = (hi.values - lo.values) / (2 * eps)
        np.testing.assert_allclose(tc.gradient[:, :, axis], fd, atol=1e-5)


@pytest.mark.parametrize("layout", [("bezier", 6), ("nurbs", 4, 9), ("nurbs", 3, 5)])
def test_tangent_bound_holds_everywhere(layout: tuple) -> None:
    start, goal = (49.0, 2.0), (1.0, 45.0)
    if layout[0] == "bezier":
        model = CurveModel.bezier(start, goal, layout[1])
    else:
        model = CurveModel.nurbs(start, goal, layout[1], layout[2])
    rng = np.random.default_rng(7)
    for _ in range(5):
        pts = np.linspace(start, goal, model.n_points) + rng.normal(0, 8, (model.n_points, 2))
        w = np.concatenate([[1.0], rng.uniform(0.2, 5.0, model.n_points - 2), [1.0]])
        theta = model.pack(pts, w)
        edges, bound = tangent_bounds(model, theta)
        u = np.linspace(*model.domain, 20001)
        speed = np.linalg.norm(model.curve(theta).derivative(u), axis=1)
        piece = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, bound.size - 1)
        assert np.all(speed <= bound[piece] * (1 + 1e-9))
        # ... and is not absurdly loose.
        assert bound.max() < 20.0 * speed.max()


def _dense_clearance(scenario: Scenario, model: CurveModel, theta: np.ndarray) -> float:
    xy = model.curve(theta).evaluate(np.linspace(*model.domain, 400_001))
    found = classify_points(scenario, xy)
    assert np.all(found.classes == PointClass.ACCEPTABLE)
    return float(found.min_clearance.min())


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_certificate_is_a_lower_bound(name: str, case1: Scenario, case2: Scenario) -> None:
    scenario = case1 if name == "case1" else case2
    model, theta = _table2(scenario)
    dense = _dense_clearance(scenario, model, theta)
    cert = certify_curve(model, theta, scenario.arm, scenario.obstacles, 0.9 * dense)
    assert cert.ok
    assert 0.9 * dense <= cert.lower_bound_cm <= dense


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_certificate_refuses_more_than_the_true_clearance(
    name: str, case1: Scenario, case2: Scenario
) -> None:
    scenario = case1 if name == "case1" else case2
    model, theta = _table2(scenario)
    dense = _dense_clearance(scenario, model, theta)
    cert = certify_curve(model, theta, scenario.arm, scenario.obstacles, dense + 1e-3)
    assert not cert.ok


def test_certificate_refutes_a_colliding_curve(case2: Scenario) -> None:
    model = CurveModel.bezier(case2.start, case2.goal, 2)
    theta = model.pack(np.array([case2.start, (25.0, 23.0), case2.goal]), np.ones(3))
    xy = model.curve(theta).evaluate(np.linspace(0.0, 1.0, 2001))
    assert np.any(classify_points(case2, xy).classes != PointClass.ACCEPTABLE)
    cert = certify_curve(model, theta, case2.arm, case2.obstacles, 0.0)
    assert not cert.ok and cert.reason
    assert 0.0 <= cert.failed_at <= 1.0


@pytest.mark.parametrize("layout", ["bezier", "nurbs"])
def test_window_constraint_jacobian_equals_finite_differences(case2: Scenario, layout: str):
    """What SLSQP gets: the window minima and their Jacobian by the curve parameters."""
    from planners.optimised._optimise import CurveProblem

    if layout == "bezier":
        model = CurveModel.bezier(case2.start, case2.goal, 4)
        theta = model.pack(TABLE2_POINTS, TABLE2_WEIGHTS)
    else:
        model = CurveModel.nurbs(case2.start, case2.goal, 4, 7)
        theta = model.fit(_tips(case2))
    d = theta.size
    problem = CurveProblem(
        model=model,
        arm=case2.arm,
        obstacles=case2.obstacles,
        required_cm=0.1,
        samples=np.linspace(*model.domain, 16 * 8),
        window=8,
        lower=np.full(d, -100.0),
        upper=np.full(d, 100.0),
    )
    values, jac = problem.constraints_and_jacobian(theta)
    np.testing.assert_allclose(values, problem.constraints(theta))
    assert values.size == 16 * (len(case2.obstacles) + 5)
    eps = 1e-6
    steps = eps * np.eye(d)
    fd = np.stack(
        [
            (problem.constraints(theta + s) - problem.constraints(theta - s)) / (2 * eps)
            for s in steps
        ],
        axis=1,
    )
    np.testing.assert_allclose(jac, fd, atol=1e-5)

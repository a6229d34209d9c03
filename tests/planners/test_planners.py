"""Planner interface: the paper's planners, and the planner shutting down."""

from __future__ import annotations

import numpy as np
import pytest

from harness.core.fields import Fields
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass
from planners import (
    Budget,
    BudgetTracker,
    Found,
    NoPath,
    PathRejected,
    Planner,
    PlanningError,
    SampledPath,
    build_planner,
)
from tests.oracles import classify_loop


@pytest.mark.parametrize("name", ["bezier", "nurbs", "nurbs_uniform"])
def test_paper_paths_join_start_and_goal_and_stay_acceptable(case2, name: str) -> None:
    result = build_planner(case2, name).plan(case2)
    xy = result.path.xy
    np.testing.assert_allclose(xy[[0, -1]], [case2.start, case2.goal], atol=1e-9)
    assert all(classify_loop(case2, x, y)[0] == PointClass.ACCEPTABLE for x, y in xy)
    assert result.check.min_clearance_cm > 0.0
    assert result.check.q.shape == (len(xy), 2)


def test_nurbs_samples_its_interior_knots(case2) -> None:
    u = build_planner(case2, "nurbs").generate(case2).u
    assert 1.0 in u
    assert np.all(np.diff(u) > 0)


def test_a_path_through_an_obstacle_shuts_the_planner_down(edited_case) -> None:
    # Pull the Bezier curve through obstacle 2 at (18, 31).
    path = edited_case(("[23.0, 23.0], [3.0, 31.0]", "[23.0, 23.0], [22.0, 35.0]"))
    scenario = load_scenario(path)
    planner = build_planner(scenario, "bezier")
    xy = planner.generate(scenario).xy
    # The oracle is a plain loop over samples and obstacles, not the classify_points that
    # check_path calls.
    found = [classify_loop(scenario, x, y) for x, y in xy]
    first = next(i for i, (c, _) in enumerate(found) if c != PointClass.ACCEPTABLE)
    with pytest.raises(PathRejected) as err:
        planner.plan(scenario)
    assert err.value.sample == first
    assert err.value.reason == PointClass.COLLISION == found[first][0]
    assert err.value.obstacle == found[first][1] == 1  # obstacle 2 of Table 1, 0-based
    assert f"sample {first}" in str(err.value)


def test_a_curve_that_misses_the_start_is_refused(edited_case) -> None:
    path = edited_case(("[0.0, 0.0, 0.0, 1.0, 1.0, 3.0, 3.0, 3.0]", '"periodic-uniform"'))
    scenario = load_scenario(path)
    with pytest.raises(PlanningError, match="misses the scenario's start"):
        build_planner(scenario, "nurbs").plan(scenario)


def test_solve_wraps_generate_and_times_it(case2) -> None:
    planner = build_planner(case2, "bezier")
    sol = planner.solve(case2, budget_s=1.0, seed=3)
    np.testing.assert_array_equal(sol.path.xy, planner.generate(case2).xy)
    assert sol.stats.deterministic
    assert 0.0 < sol.stats.time_s < 1.0


def test_a_planner_needs_search_generate_or_solve() -> None:
    with pytest.raises(TypeError, match=r"must implement search\(\), generate\(\) or solve"):

        class Empty(Planner):
            kind = "empty"

            @classmethod
            def from_fields(cls, name, fields):  # type: ignore[no-untyped-def]
                return cls(name)

            def inputs(self):  # type: ignore[no-untyped-def]
                return {}


def test_no_path_names_its_reason_and_refuses_unknown_ones() -> None:
    err = NoPath("shortest", "disconnected", "start and goal in different components")
    assert err.reason == "disconnected"
    assert "no path: disconnected" in str(err)
    with pytest.raises(ValueError, match="budget, start_enclosed"):
        NoPath("shortest", "bad luck")


def test_a_joint_path_is_checked_on_its_own_angles(case2) -> None:
    from harness.core.kinematics import elbow_down_ik, forward_kinematics, inverse_kinematics
    from planners import SampledPath, check_path

    xy = build_planner(case2, "bezier").generate(case2).xy
    q = inverse_kinematics(case2.arm, xy)
    check = check_path(case2, "j", SampledPath(np.arange(len(q), dtype=float), xy, q))
    np.testing.assert_allclose(check.q, q)
    # The same tips on the other IK branch: the check must use these angles, not re-solve IK.
    q_down = elbow_down_ik(case2.arm, xy, check=False)
    _, tip = forward_kinematics(case2.arm, q_down)
    np.testing.assert_allclose(tip, xy, atol=1e-9)
    outside = np.flatnonzero(
        (q_down[:, 0] < case2.arm.shoulder_limits[0])
        | (q_down[:, 0] > case2.arm.shoulder_limits[1])
    )
    assert outside.size  # elbow-down starts with the shoulder below the table (theta1 < 0)
    with pytest.raises(PathRejected) as err:
        check_path(case2, "j", SampledPath(np.arange(len(q), dtype=float), xy, q_down))
    assert err.value.sample == int(outside[0])
    assert err.value.reason == PointClass.JOINT_LIMITS
    # Angles whose tips are not the path's tips are refused.
    with pytest.raises(PlanningError, match="not the forward kinematics"):
        check_path(case2, "j", SampledPath(np.arange(len(q), dtype=float), xy, q + 0.01))


class _Counted(Planner):
    """A search that spends a fixed count of checks and iterations, and logs its steps."""

    kind = "counted"
    work_units = ("checks", "iterations")
    input_names = ("checks",)

    def __init__(self, name: str, checks: int) -> None:
        super().__init__(name)
        self.checks = checks
        self.log: list[str] = []

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> _Counted:
        return cls(name, fields.integer("checks"))

    def search(self, scenario: Scenario, tracker: BudgetTracker, *, seed: int) -> Found:
        self.log.append("search")

        def sample() -> SampledPath:
            self.log.append("sample")
            return SampledPath(np.array([0.0, 1.0]), np.array([scenario.start, scenario.goal]))

        return Found(sample, checks=self.checks, iterations=3, states=7, extra={"x_cm": 2.0})


def test_solve_judges_a_search_on_its_final_counts_then_samples_it(case2) -> None:
    planner = _Counted("c", checks=50)
    assert planner.inputs() == {"checks": 50}
    planner.budget = Budget(60.0, checks=50, iterations=3)  # exactly the counts: within
    sol = planner.solve(case2, budget_s=60.0, seed=0)
    assert planner.log == ["search", "sample"]
    assert (sol.stats.collision_checks, sol.stats.iterations, sol.stats.states) == (50, 3, 7)
    assert sol.stats.deterministic and sol.stats.extra == {"x_cm": 2.0}
    assert 0.0 < sol.stats.time_s < 60.0
    np.testing.assert_array_equal(sol.path.xy, [case2.start, case2.goal])
    for budget, kind in ((Budget(60.0, checks=49), "work"), (Budget(1e-9), "time")):
        planner.budget, planner.log = budget, []
        with pytest.raises(NoPath) as err:
            planner.solve(case2, budget_s=budget.time_s, seed=0)
        assert (err.value.reason, err.value.budget_kind) == ("budget", kind)
        assert planner.log == ["search"]  # a run over its budget is never sampled

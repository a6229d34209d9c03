"""Planner interface: the registry, the paper's planners, and the planner shutting down."""

from __future__ import annotations

import numpy as np
import pytest

from harness.scenario import load_scenario
from harness.workspace import PointClass
from planners import PathRejected, PlanningError, known_kinds, planner_class
from tests.oracles import classify_loop


def test_registry_finds_each_planner_module_by_kind() -> None:
    assert {"bezier", "nurbs"} <= set(known_kinds())
    assert planner_class("nurbs").kind == "nurbs"
    with pytest.raises(KeyError, match="known kinds: bezier, line, nurbs"):
        planner_class("rrt-connect-ultra")


@pytest.mark.parametrize("name", ["bezier", "nurbs", "nurbs_uniform"])
def test_paper_paths_join_start_and_goal_and_stay_acceptable(case2, name: str) -> None:
    result = case2.planners[name].plan(case2)
    xy = result.path.xy
    np.testing.assert_allclose(xy[[0, -1]], [case2.start, case2.goal], atol=1e-9)
    assert all(classify_loop(case2, x, y)[0] == PointClass.ACCEPTABLE for x, y in xy)
    assert result.check.min_clearance_cm > 0.0
    assert result.check.q.shape == (len(xy), 2)


def test_nurbs_samples_its_interior_knots(case2) -> None:
    u = case2.planners["nurbs"].generate(case2).u
    assert 1.0 in u
    assert np.all(np.diff(u) > 0)


def test_a_path_through_an_obstacle_shuts_the_planner_down(edited_case) -> None:
    # Pull the Bezier curve through obstacle 2 at (18, 31).
    path = edited_case(("[23.0, 23.0], [3.0, 31.0]", "[23.0, 23.0], [22.0, 35.0]"))
    scenario = load_scenario(path)
    planner = scenario.planners["bezier"]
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
        scenario.planners["nurbs"].plan(scenario)

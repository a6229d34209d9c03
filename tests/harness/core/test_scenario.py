"""Scenario files: the paper's cases load, and every kind of bad input is named precisely."""

from __future__ import annotations

import math

import pytest

from harness.core.errors import ScenarioError
from harness.core.geometry import Circle
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from planners import build_planner, build_planners

CP = "control_points = [[49.0, 2.0], [29.0, 6.0], [23.0, 23.0], [3.0, 31.0], [1.0, 45.0]]"


def test_paper_cases_hold_tables_1_and_2(case1, case2) -> None:
    assert [ob.center for ob in case1.obstacles] == [(37, 15), (35, 36), (15, 36), (-11, 39)]
    assert [ob.center for ob in case2.obstacles] == [(34, 17), (18, 31), (8, 42), (-12, 36)]
    assert all(isinstance(ob, Circle) and ob.radius == 5.0 for ob in case1.obstacles)
    built = build_planners(case2)
    assert built["bezier"].curve.weights.tolist() == [1.0, 1.5, 1.0, 1.0, 1.0]  # type: ignore[attr-defined]
    assert built["nurbs"].curve.knots.tolist() == [0, 0, 0, 1, 1, 3, 3, 3]  # type: ignore[attr-defined]
    assert built["nurbs_uniform"].curve.knots.tolist() == [0, 0, 0, 1, 2, 3, 3, 3]  # type: ignore[attr-defined]
    assert case2.planners["nurbs"].kind == "nurbs"
    assert case2.min_clearance_cm == 0.0
    assert case1.arm.link_lengths == (30.0, 20.0)
    assert case1.arm.effective_inner_radius == pytest.approx(20.0)
    assert case2.paper_results["bezier"].length_cm == 66.7018
    assert len(case2.digest) == 64


def test_the_shapes_example_loads_rectangles_and_polygons() -> None:
    from tests.conftest import SCENARIOS

    sc = load_scenario(SCENARIOS / "shapes.toml")
    assert {ob.shape for ob in sc.obstacles} == {"circle", "rectangle", "polygon"}


def _cases():
    return [
        pytest.param((("[arm]", "[arm"),), "", "not valid TOML", id="malformed"),
        pytest.param(
            (("link_radius = 0.0", "link_radius = 0.0\ncolour = 'red'"),),
            "arm.colour",
            "unknown key; this table accepts",
            id="unknown-key",
        ),
        pytest.param(
            (("link_lengths = [30.0, 20.0]", "# no lengths"),),
            "arm.link_lengths",
            "missing required key",
            id="missing-key",
        ),
        pytest.param(
            (("radius = 5.0", "radius = nan"),), "obstacles[0].radius", "finite", id="nan"
        ),
        pytest.param(
            (("x_range = [-50.0, 50.0]", "x_range = [-inf, 50.0]"),),
            "workspace.x_range[0]",
            "finite",
            id="infinite",
        ),
        pytest.param(
            (("link_lengths = [30.0, 20.0]", "link_lengths = [30.0, -20.0]"),),
            "arm.link_lengths",
            "positive",
            id="negative-length",
        ),
        pytest.param(
            (("radius = 5.0", "radius = 0.0"),), "obstacles[0].radius", "positive", id="zero-radius"
        ),
        pytest.param(
            (("link_radius = 0.0", "link_radius = -1.0"),),
            "arm.link_radius",
            ">= 0",
            id="negative-link-radius",
        ),
        pytest.param(
            (("start = [49.0, 2.0]", "start = [49.9, 10.0]"),),
            "task.start",
            "beyond the arm's reach",
            id="start-out-of-reach",
        ),
        pytest.param(
            (("goal = [1.0, 45.0]", "goal = [34.0, 17.0]"),),
            "task.goal",
            "touches obstacle 1",
            id="goal-in-collision",
        ),
        pytest.param(
            (("[0.0, 0.0, 0.0, 1.0, 1.0, 3.0, 3.0, 3.0]", "[0.0, 0.0, 0.0, 1.0, 3.0, 3.0, 3.0]"),),
            "planners.nurbs.knot_vector",
            "8 knots, has 7",
            id="knot-vector-length",
        ),
        pytest.param(
            (
                (
                    "[0.0, 0.0, 0.0, 1.0, 1.0, 3.0, 3.0, 3.0]",
                    "[0.0, 0.0, 0.0, 2.0, 1.0, 3.0, 3.0, 3.0]",
                ),
            ),
            "planners.nurbs.knot_vector",
            "must not decrease",
            id="knot-vector-decreasing",
        ),
        pytest.param(
            (("weights = [1.0, 1.5, 1.0, 1.0, 1.0]", "weights = [1.0, -1.5, 1.0, 1.0, 1.0]"),),
            "planners.bezier.weights",
            "negative",
            id="negative-weight",
        ),
        pytest.param(
            (("weights = [1.0, 1.5, 1.0, 1.0, 1.0]", "weights = [0.0, 0.0, 0.0, 0.0, 0.0]"),),
            "planners.bezier.weights",
            "all be zero",
            id="all-zero-weights",
        ),
        pytest.param(
            (("order = 3", "order = 6"),),
            "planners.nurbs.order",
            "needs at least 6 control points",
            id="order-too-high",
        ),
        pytest.param(
            (('kind = "bezier"', 'kind = "bezier"\ndegree = 6'),),
            "planners.bezier.degree",
            "has degree 4",
            id="bezier-degree",
        ),
        pytest.param(
            (('kind = "bezier"', 'kind = "dstar"'),),
            "planners.bezier.kind",
            "known kinds: astar, astar_joint, bezier",
            id="unknown-planner-kind",
        ),
        pytest.param(
            (('shape = "circle"', 'shape = "star"'),),
            "obstacles[0].shape",
            "known shapes: circle, rectangle, polygon",
            id="unknown-shape",
        ),
        pytest.param(
            (("format = 1", "format = 2"),), "format", "reads scenario format 1", id="format"
        ),
        pytest.param(
            (('kind = "bezier"', 'kind = "bezier"\nbudget_s = 0.0'),),
            "planners.bezier.budget_s",
            "must be positive",
            id="zero-budget",
        ),
        pytest.param(
            (('kind = "bezier"', 'kind = "bezier"\nseeds = 0'),),
            "planners.bezier.seeds",
            "at least 1",
            id="zero-seeds",
        ),
        pytest.param(
            (('kind = "bezier"', 'kind = "bezier"\nsmoothing = 2'),),
            "planners.bezier.smoothing",
            "unknown key; this table accepts: budget_s, control_points",
            id="unknown-planner-option",
        ),
        pytest.param(
            (("min_clearance_cm = 0.0", "min_clearance_cm = -1.0"),),
            "task.min_clearance_cm",
            ">= 0",
            id="negative-clearance-margin",
        ),
        pytest.param(
            (("min_clearance_cm = 0.0", "min_clearance_cm = 40.0"),),
            "task.min_clearance_cm",
            "larger than the free space around the start",
            id="clearance-margin-too-large",
        ),
    ]


def _load_and_build(path) -> Scenario:
    """Load a scenario and build its planners, as the command line does before it runs."""
    scenario = load_scenario(path)
    build_planners(scenario)
    return scenario


@pytest.mark.parametrize(("edits", "field", "fragment"), _cases())
def test_bad_input_names_file_field_and_value(edited_case, edits, field, fragment) -> None:
    path = edited_case(*edits)
    with pytest.raises(ScenarioError) as err:
        _load_and_build(path)
    message = str(err.value)
    assert str(path) in message
    assert err.value.field == field
    assert fragment in message


def test_truncated_file_is_reported(edited_case, tmp_path) -> None:
    full = edited_case().read_text(encoding="utf-8")
    cut = tmp_path / "truncated.toml"
    cut.write_text(full[: full.index(CP) + 30], encoding="utf-8")
    with pytest.raises(ScenarioError, match="not valid TOML") as err:
        load_scenario(cut)
    assert str(cut) in str(err.value)


def test_missing_file_is_reported(tmp_path) -> None:
    with pytest.raises(ScenarioError, match="cannot read the file"):
        load_scenario(tmp_path / "nope.toml")


def test_the_value_is_quoted_in_the_message(edited_case) -> None:
    path = edited_case(("radius = 5.0", "radius = -2.5"))
    with pytest.raises(ScenarioError, match=r"\(got -2\.5\)"):
        load_scenario(path)


def test_a_planner_name_not_in_the_scenario_lists_the_known_ones(case2) -> None:
    with pytest.raises(ScenarioError, match="it has: bezier, nurbs, nurbs_uniform, shortest"):
        case2.planner("dstar")


def test_knot_rules_expand_to_the_paper_vectors(edited_case) -> None:
    path = edited_case(("[0.0, 0.0, 0.0, 1.0, 1.0, 3.0, 3.0, 3.0]", '"open-uniform"'))
    nurbs = build_planner(load_scenario(path), "nurbs")
    assert nurbs.curve.knots.tolist() == [0, 0, 0, 1, 2, 3, 3, 3]  # type: ignore[attr-defined]
    assert not math.isnan(nurbs.curve.arc_length())  # type: ignore[attr-defined]

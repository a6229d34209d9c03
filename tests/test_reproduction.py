"""The reproduction itself: Table 2 gives the paper's Case 2 Bezier length."""

from __future__ import annotations

import pytest

from harness.bench.run import plan_scenario
from tests.conftest import SCENARIOS
from tests.oracles import scenario_arc_length

# The paper's 66.7018 cm matches a polyline through 101 samples of the curve, whose true arc
# length is 6e-4 cm longer: the claim is agreement to 0.01 cm, not to the last digit.
PAPER_TOLERANCE_CM = 0.01


@pytest.mark.parametrize("planner", ["bezier", "nurbs", "nurbs_uniform"])
def test_arc_lengths_equal_geomdl_and_scipy_quadrature(case2, planner: str) -> None:
    want = scenario_arc_length(SCENARIOS / "case2.toml", planner)
    assert plan_scenario(case2, planner).arc_length_cm == pytest.approx(want, abs=1e-8)


def test_table_2_reproduces_the_case_2_bezier_length(case2) -> None:
    run = plan_scenario(case2, "bezier")
    paper = case2.paper_results["bezier"].length_cm
    assert paper == 66.7018  # Table 3 of the paper, as REFERENCE.md quotes it
    assert run.arc_length_cm == pytest.approx(paper, abs=PAPER_TOLERANCE_CM)
    assert run.plan.check.min_clearance_cm > 0.0


def test_the_uniform_nurbs_reading_lands_near_case_2s_published_length(case2) -> None:
    paper = case2.paper_results["nurbs_uniform"].length_cm
    assert paper == 68.8791
    assert plan_scenario(case2, "nurbs_uniform").arc_length_cm == pytest.approx(paper, abs=0.04)
    assert abs(plan_scenario(case2, "nurbs").arc_length_cm - paper) > 0.5


def test_table_2_does_not_reproduce_case_1(case1) -> None:
    # The paper prints one Table 2 for both cases, but Case 1's published length differs:
    # its inputs are not published, and this project does not fit them.
    run = plan_scenario(case1, "bezier")
    assert abs(run.arc_length_cm - case1.paper_results["bezier"].length_cm) > 0.1

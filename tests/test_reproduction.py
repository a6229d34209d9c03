"""The reproduction itself: Table 2 gives the paper's Case 2 Bezier length."""

from __future__ import annotations

import pytest

from harness.pipeline import plan_scenario


def test_table_2_reproduces_the_case_2_bezier_length(case2) -> None:
    run = plan_scenario(case2, "bezier")
    paper = case2.paper_results["bezier"].length_cm
    assert paper == 66.7018
    assert run.arc_length_cm == pytest.approx(paper, abs=0.01)
    assert run.plan.check.min_clearance_cm > 0.0


def test_table_2_does_not_reproduce_case_1(case1) -> None:
    # The paper prints one Table 2 for both cases, but Case 1's published length differs:
    # its inputs are not published, and this project does not fit them.
    run = plan_scenario(case1, "bezier")
    assert abs(run.arc_length_cm - case1.paper_results["bezier"].length_cm) > 0.1

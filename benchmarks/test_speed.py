"""Speed targets, measured with pytest-benchmark (`make benchmark` prints the figures).

Targets on a 2-core machine: workspace analysis at 1 mm under 0.5 s; one Bezier or NURBS plan
with its validation under 2 ms.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from harness.scenario import load_scenario
from harness.workspace import analyse_workspace

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module", params=["case1", "case2"])
def scenario(request):
    return load_scenario(SCENARIOS / f"{request.param}.toml")


def test_workspace_analysis_1mm(benchmark, scenario) -> None:
    wsmap = benchmark(analyse_workspace, scenario, resolution=0.1)
    assert wsmap.classes.size == 1001 * 501


def test_workspace_analysis_5mm(benchmark, scenario) -> None:
    benchmark(analyse_workspace, scenario, resolution=0.5)


@pytest.mark.parametrize("planner", ["bezier", "nurbs", "nurbs_uniform"])
def test_plan_and_validate(benchmark, scenario, planner: str) -> None:
    result = benchmark(scenario.planners[planner].plan, scenario)
    assert result.check.min_clearance_cm > 0.0

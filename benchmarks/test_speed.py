"""Speed targets, measured with pytest-benchmark (`make benchmark` prints the figures).

Targets on a 2-core machine: workspace analysis at 1 mm under 0.5 s; one Bezier or NURBS plan
with its validation under 2 ms.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from harness.core.scenario_file import load_scenario
from harness.core.workspace import analyse_workspace
from planners import build_planner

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
    result = benchmark(build_planner(scenario, planner).plan, scenario)
    assert result.check.min_clearance_cm > 0.0


@pytest.mark.parametrize("planner", ["bezier", "nurbs", "nurbs_uniform"])
def test_curve_arc_length(benchmark, scenario, planner: str) -> None:
    curve = build_planner(scenario, planner).curve
    assert benchmark(curve.arc_length) > 60.0


def test_build_mujoco_model(benchmark, scenario) -> None:
    from harness.sim.model import build_model

    benchmark(build_model, scenario)


def test_kinematic_replay_10k_samples(benchmark, scenario) -> None:
    import numpy as np

    from harness.core.kinematics import inverse_kinematics
    from harness.sim.model import build_model
    from harness.sim.replay import kinematic_replay

    arm_model = build_model(scenario)
    xy = build_planner(scenario, "bezier").plan(scenario).path.xy
    q = np.tile(inverse_kinematics(scenario.arm, xy), (10, 1))
    benchmark.extra_info["samples"] = len(q)
    report = benchmark(kinematic_replay, arm_model, scenario, q)
    assert report.disagreements.size == 0


def test_render_30_frames(benchmark, scenario) -> None:
    import numpy as np

    from harness.sim.model import build_model
    from harness.sim.video import render_frames

    arm_model = build_model(scenario)
    t = np.linspace(0.0, 1.0, 31)
    q = np.column_stack([np.linspace(0.2, 2.0, 31), np.linspace(-0.5, -2.0, 31)])
    try:
        next(render_frames(arm_model, t[:2], q[:2], fps=2))
    except Exception as e:  # no GL backend here: say so rather than fail the speed run
        pytest.skip(f"no GL backend: {e}")

    def render() -> int:
        return sum(1 for _ in render_frames(arm_model, t, q, fps=30))

    assert benchmark(render) == 31

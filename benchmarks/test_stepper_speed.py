"""Speed of the stepper physics (``hw.twin.stepper``): the case-1 Bezier trajectory (3.17 s of
motion, plus 0.3 s of settling) driven from its plan's step times, at the default 0.25 ms time
step. Target: at least 10x real time, so under a tenth of the simulated duration (the target
below is for the 3.45 s this trajectory simulates).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import pytest

from harness.bench.run import plan_scenario
from harness.core.scenario_file import load_scenario
from harness.sim.model import build_model
from hw.config import load_config
from hw.plan import plan_steps
from hw.twin.stepper import commanded_from_plan, stepper_replay

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module")
def commanded():
    scenario = load_scenario(SCENARIOS / "case1.toml")
    trajectory = plan_scenario(scenario, "bezier").trajectory
    config = load_config()
    plan = plan_steps(config, trajectory.time_s, trajectory.q_rad)
    return build_model(scenario), config.drive, commanded_from_plan(plan)


def test_stepper_physics_3s_trajectory(benchmark, commanded) -> None:
    model, drive, (time_s, q_rad) = commanded
    walls: list[float] = []
    reports = []

    def once() -> None:
        t0 = time.perf_counter()
        reports.append(stepper_replay(model, drive, time_s, q_rad))
        walls.append(time.perf_counter() - t0)

    benchmark.pedantic(once, rounds=10, iterations=1, warmup_rounds=1)
    report = reports[-1]
    factor = report.duration_s / statistics.median(walls)
    benchmark.extra_info["real_time_factor"] = round(factor, 1)
    benchmark.extra_info["figure"] = (
        f"stepper physics: {report.duration_s:.2f} s simulated at dt "
        f"{report.timestep_s * 1e3:g} ms in {statistics.median(walls) * 1e3:.0f} ms, "
        f"{factor:.0f}x real time (target >= 10x)"
    )
    assert not report.lost_any

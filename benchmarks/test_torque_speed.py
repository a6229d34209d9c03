"""Speed of the torque-limited time law and of the torque check (issue 18).

Targets: the torque law times a paper path (case 1's Bezier, its checked samples prepared
outside the timed part) in 10 ms or less; the torque check of a 10,000-sample trajectory takes
20 ms or less. The fit of each joint's limit line is cached per drive and speed limit; the
cache is emptied before each round, so that every round times the path from scratch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness.bench.run import plan_scenario
from harness.core.scenario_file import load_scenario
from harness.core.torque import torque_check
from harness.core.torque_law import fit_torque_limit, time_parameterise_torque

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
CHECK_SAMPLES = 10_000


@pytest.fixture(scope="module")
def paper_path():
    scenario = load_scenario(SCENARIOS / "case1.toml")
    run = plan_scenario(scenario, "bezier")
    return scenario, run.plan.check.q, run.plan.path.xy


def test_torque_law_case1_bezier(benchmark, paper_path) -> None:
    scenario, q, xy = paper_path
    timed = benchmark.pedantic(
        time_parameterise_torque,
        args=(scenario.arm, scenario.drive, q, xy),
        setup=fit_torque_limit.cache_clear,
        rounds=100,
        warmup_rounds=1,
    )
    assert timed.margin >= scenario.drive.safety_factor
    benchmark.extra_info["figure"] = (
        f"torque law on case 1's Bezier ({q.shape[0]} path samples): {timed.time_s[-1]:.3f} s "
        f"of motion, {timed.time_s.size} samples, torque margin {timed.margin:.2f}"
    )


@pytest.fixture(scope="module")
def long_trajectory(paper_path):
    """Case 1's Bezier timed by the torque law on a grid of CHECK_SAMPLES samples."""
    scenario, q, xy = paper_path
    timed = time_parameterise_torque(scenario.arm, scenario.drive, q, xy)
    for _ in range(5):  # the slow-down on a finer grid changes the duration a little
        if timed.time_s.size == CHECK_SAMPLES:
            break
        dt = timed.time_s[-1] / (CHECK_SAMPLES - 1) * (1.0 + 1e-9)
        timed = time_parameterise_torque(scenario.arm, scenario.drive, q, xy, dt=dt)
    assert timed.time_s.size == CHECK_SAMPLES
    return scenario, timed.time_s, timed.q_rad


def test_torque_check_10k_samples(benchmark, long_trajectory) -> None:
    scenario, t, q = long_trajectory
    report = benchmark(torque_check, scenario.drive, scenario.arm, t, q)
    assert np.isfinite(report.margin)
    assert report.ok, report.summary()

"""Speed of the grid planners (`make benchmark` prints the figures; results/speed.md lists them).

Target on a 2-core machine: ``shortest`` on a paper case in 20 ms or less (median), the
free-space test of the grid planners (compiled) against the numpy classifier on the same
points, side by side.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness.core.scenario_file import load_scenario
from harness.core.workspace import classify_points
from planners import build_planner
from planners.grid._freespace import FreeSpace

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module", params=["case1", "case2"])
def scenario(request):
    return load_scenario(SCENARIOS / f"{request.param}.toml")


def test_shortest(benchmark, scenario) -> None:
    planner = build_planner(scenario, "shortest")
    planner.solve(scenario, budget_s=10.0, seed=0)  # compile the kernel outside the timing
    sol = benchmark(planner.solve, scenario, budget_s=10.0, seed=0)
    benchmark.extra_info["length_cm"] = sol.stats.extra["taut_length_cm"]
    benchmark.extra_info["collision_checks"] = sol.stats.collision_checks


def test_astar(benchmark, scenario) -> None:
    planner = build_planner(scenario, "astar")
    planner.solve(scenario, budget_s=10.0, seed=0)
    benchmark(planner.solve, scenario, budget_s=10.0, seed=0)


def test_astar_joint(benchmark, scenario) -> None:
    planner = build_planner(scenario, "astar_joint")
    benchmark.pedantic(planner.solve, (scenario,), {"budget_s": 10.0, "seed": 0}, rounds=5)


POINTS = np.random.default_rng(0).uniform([-50.0, 0.0], [50.0, 50.0], (100_000, 2))


def test_free_space_compiled_100k(benchmark, scenario) -> None:
    space = FreeSpace(scenario, 0.0)
    space.free(POINTS[:10])
    benchmark.extra_info["points"] = len(POINTS)
    benchmark(space.free, POINTS)


def test_free_space_numpy_100k(benchmark, scenario) -> None:
    benchmark.extra_info["points"] = len(POINTS)
    benchmark(classify_points, scenario, POINTS)


SEGMENT_STARTS = POINTS[:2_000]
SEGMENT_ENDS = SEGMENT_STARTS + np.random.default_rng(1).normal(scale=2.0, size=(2_000, 2))


def test_free_space_segments_compiled_2k(benchmark, scenario) -> None:
    # The grid planners' line-of-sight test: 2,000 short segments sampled every 0.05 cm.
    space = FreeSpace(scenario, 0.01)
    space.segments_free(SEGMENT_STARTS[:2], SEGMENT_ENDS[:2], 0.05)
    benchmark.extra_info["segments"] = len(SEGMENT_STARTS)
    benchmark(space.segments_free, SEGMENT_STARTS, SEGMENT_ENDS, 0.05)


def test_free_space_bisect_compiled_2k(benchmark, scenario) -> None:
    # The taut string's boundary search: 2,000 rays, 20 halvings each.
    space = FreeSpace(scenario, 0.01)
    base, direction = SEGMENT_STARTS, SEGMENT_ENDS - SEGMENT_STARTS
    lo, hi = np.zeros(len(base)), np.ones(len(base))
    space.bisect(base[:2], direction[:2], lo[:2], hi[:2], 2)
    benchmark.extra_info["rays"] = len(base)
    benchmark(space.bisect, base, direction, lo, hi, 20)

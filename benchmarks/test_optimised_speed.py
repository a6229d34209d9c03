"""Speed of the optimised curves (issue 8, section 6), printed by `make benchmark`.

Target: ``bezier_opt`` and ``nurbs_opt`` with the gradient optimiser (SLSQP) within 1 % of
the reference length (the ``shortest`` planner) at the same clearance in at most 100 ms
median. Beside it, for each metaheuristic over several seeds: how often it ends with a
certified curve, its length, and the time its best sample-feasible length first came within
1 % of the reference (from the run's history).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from harness.scenario import Scenario, load_scenario
from planners import NoPath
from planners.optimised._optimise import METAHEURISTICS
from planners.optimised._planner import OptimisedCurvePlanner, shortest_reference
from planners.optimised.bezier_opt import OptimisedBezierPlanner
from planners.optimised.nurbs_opt import OptimisedNurbsPlanner

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
WITHIN = 0.01  # the target: 1 % of the reference length
SLSQP_REPEATS = 9
META_SEEDS = 5
META_BUDGET_S = 1.0


@pytest.fixture(scope="module", params=["case1", "case2"])
def scenario(request: Any) -> Scenario:
    return load_scenario(SCENARIOS / f"{request.param}.toml")


@pytest.fixture(scope="module")
def reference(scenario: Scenario) -> np.ndarray:
    try:
        return shortest_reference(scenario)
    except Exception as e:  # the 'shortest' planner lands with issue 8's grid planners
        pytest.skip(f"no reference path: {e}")


def _length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def _planner(kind: str, reference: np.ndarray, **options: Any) -> OptimisedCurvePlanner:
    def fixed(_: Scenario) -> np.ndarray:
        return reference

    if kind == "bezier_opt":
        return OptimisedBezierPlanner(kind, degree=6, reference=fixed, **options)
    return OptimisedNurbsPlanner(kind, order=4, n_points=8, reference=fixed, **options)


@pytest.mark.parametrize("kind", ["bezier_opt", "nurbs_opt"])
def test_optimised_curve_slsqp(benchmark, capsys, scenario, reference, kind: str) -> None:
    planner = _planner(kind, reference, optimizer="slsqp")
    solution = benchmark(planner.solve, scenario, budget_s=1.0, seed=0)
    ref_length = _length(reference)
    length = planner.curve.arc_length()
    gap = length / ref_length - 1.0
    benchmark.extra_info.update(length_cm=length, reference_cm=ref_length, gap=gap)
    with capsys.disabled():
        print(
            f"\n{scenario.name} {kind} slsqp: median {benchmark.stats.stats.median * 1e3:.1f} ms "
            f"(target <= 100 ms), length {length:.4f} cm, reference {ref_length:.4f} cm, gap "
            f"{100 * gap:+.3f} % (target within 1 %), certified clearance >= "
            f"{solution.stats.extra['certified_clearance_cm']:.4f} cm"
        )
    assert abs(gap) <= WITHIN


def _time_to(history: tuple[tuple[float, float], ...], target: float) -> float:
    for t, length in history:
        if length <= target:
            return t
    return float("nan")


@pytest.mark.parametrize("kind", ["bezier_opt", "nurbs_opt"])
def test_optimisers_side_by_side(benchmark, capsys, scenario, reference, kind: str) -> None:
    ref_length = _length(reference)
    target = (1.0 + WITHIN) * ref_length
    rows: list[str] = []

    def compare() -> None:
        runs = {
            "slsqp": [
                (_planner(kind, reference, optimizer="slsqp"), s) for s in range(SLSQP_REPEATS)
            ]
        }
        for name in METAHEURISTICS:
            runs[name] = [(_planner(kind, reference, optimizer=name), s) for s in range(META_SEEDS)]
        for name, jobs in runs.items():
            times, reach, lengths, ok = [], [], [], 0
            for planner, seed in jobs:
                try:
                    sol = planner.solve(scenario, budget_s=META_BUDGET_S, seed=seed)
                except NoPath:
                    continue
                ok += 1
                times.append(sol.stats.time_s)
                lengths.append(planner.curve.arc_length())
                reach.append(_time_to(sol.stats.history, target))
            if not ok:
                rows.append(f"| {name} | 0/{len(jobs)} | - | - | - | - |")
                continue
            gap = 100.0 * (np.median(lengths) / ref_length - 1.0)
            hit = np.asarray(reach)
            reached = (
                f"{np.nanmedian(hit) * 1e3:.0f} ({np.count_nonzero(~np.isnan(hit))}/{ok})"
                if np.any(~np.isnan(hit))
                else "never"
            )
            rows.append(
                f"| {name} | {ok}/{len(jobs)} | {np.median(lengths):.4f} | {gap:+.3f} | "
                f"{np.median(times) * 1e3:.0f} | {reached} |"
            )

    benchmark.pedantic(compare, rounds=1, iterations=1)
    with capsys.disabled():
        print(
            f"\n{scenario.name} {kind}: reference {ref_length:.4f} cm; time to within 1 % "
            f"(median over runs that got there)\n"
            "| optimiser | certified | median length [cm] | gap [%] | median time [ms] | "
            "time to 1 % [ms] |\n| --- | ---: | ---: | ---: | ---: | ---: |\n" + "\n".join(rows)
        )

"""Speed of the optimised curves, printed by `make benchmark`.

Target: ``bezier_opt`` and ``nurbs_opt`` with the gradient optimiser (SLSQP) within 1 % of
the reference length (the ``shortest`` planner) at the same clearance in at most 100 ms
median. Beside it, for each metaheuristic (mealpy's PSO, GWO, WOA and social spider
optimiser, opytimizer's BOA) over several seeds, each with the same evaluations, population and
time budget: how often it ends with a certified curve, its length, and the time its best
sample-feasible length first came within 1 % of the reference (from the run's history).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from planners import NoPath
from planners.optimised import (
    METAHEURISTICS,
    OPTIMIZER_SOURCES,
    OptimisedCurvePlanner,
    bezier_planner,
    nurbs_planner,
    shortest_reference,
)

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
WITHIN = 0.01  # the target: 1 % of the reference length
SLSQP_REPEATS = 9
META_SEEDS = 5
META_BUDGET_S = 1.0
META_OPTIONS = {"evaluations": 300, "population": 15}  # as in the scenario tables


@pytest.fixture(scope="module", params=["case1", "case2"])
def scenario(request: Any) -> Scenario:
    return load_scenario(SCENARIOS / f"{request.param}.toml")


@pytest.fixture(scope="module")
def reference(scenario: Scenario) -> np.ndarray:
    try:
        return shortest_reference(scenario)
    except Exception as e:  # a scenario without a reference path has nothing to compare
        pytest.skip(f"no reference path: {e}")


def _length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def _planner(kind: str, reference: np.ndarray, **options: Any) -> OptimisedCurvePlanner:
    def fixed(_: Scenario) -> np.ndarray:
        return reference

    if kind == "bezier_opt":
        return bezier_planner(kind, degree=6, reference=fixed, **options)
    return nurbs_planner(kind, order=4, n_points=8, reference=fixed, **options)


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


def _summary(
    name: str, runs: list[tuple[float, float, tuple]], total: int, ref: float, slsqp_length: float
) -> str:
    """One table row: certified runs, median length and gap, median times."""
    if not runs:
        return f"| {name} | 0/{total} | - | - | - | - | - |"
    times, lengths, histories = zip(*runs, strict=True)
    cells = []
    for target in ((1.0 + WITHIN) * ref, slsqp_length + 1e-3 * ref):
        hit = np.array([_time_to(h, target) for h in histories])
        got = np.count_nonzero(~np.isnan(hit))
        cells.append(f"{np.nanmedian(hit) * 1e3:.0f} ({got}/{len(runs)})" if got else "never")
    gap = 100.0 * (np.median(lengths) / ref - 1.0)
    return (
        f"| {name} | {len(runs)}/{total} | {np.median(lengths):.4f} | {gap:+.3f} | "
        f"{np.median(times) * 1e3:.0f} | {cells[0]} | {cells[1]} |"
    )


@pytest.mark.parametrize("kind", ["bezier_opt", "nurbs_opt"])
def test_optimisers_side_by_side(benchmark, capsys, scenario, reference, kind: str) -> None:
    ref_length = _length(reference)

    def solve_all(name: str, seeds: int) -> list[tuple[float, float, tuple]]:
        out = []
        for seed in range(seeds):
            options = META_OPTIONS if name in METAHEURISTICS else {}
            planner = _planner(kind, reference, optimizer=name, **options)
            try:
                sol = planner.solve(scenario, budget_s=META_BUDGET_S, seed=seed)
            except NoPath:
                continue
            out.append((sol.stats.time_s, planner.curve.arc_length(), sol.stats.history))
        return out

    results: dict[str, tuple[list[tuple[float, float, tuple]], int]] = {}

    def compare() -> None:
        results["slsqp"] = (solve_all("slsqp", SLSQP_REPEATS), SLSQP_REPEATS)
        for name in METAHEURISTICS:
            results[name] = (solve_all(name, META_SEEDS), META_SEEDS)

    benchmark.pedantic(compare, rounds=1, iterations=1)
    best = float(np.median([length for _, length, _ in results["slsqp"][0]]))
    rows = [_summary(n, runs, total, ref_length, best) for n, (runs, total) in results.items()]
    done = {n: runs for n, (runs, _) in results.items() if runs}

    def winner(key: Any) -> str:
        return min(done, key=key)

    top = max(len(runs) / total for runs, total in results.values())

    with capsys.disabled():
        print(
            f"\n{scenario.name} {kind}: reference {ref_length:.4f} cm; times to a length are "
            "medians over the runs that reached it, from each run's history of its best "
            "sample-feasible length\n"
            "| optimiser | certified | median length [cm] | gap [%] | median time [ms] | "
            "time to 1 % of the reference [ms] | time to SLSQP's length + 0.1 % [ms] |\n"
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: |\n" + "\n".join(rows) + "\n"
            f"shortest: {winner(lambda n: np.median([r[1] for r in done[n]]))}; fastest: "
            f"{winner(lambda n: np.median([r[0] for r in done[n]]))}; most often certified: "
            f"{', '.join(n for n in results if len(results[n][0]) / results[n][1] == top)}; "
            f"boa: {OPTIMIZER_SOURCES['boa']}"
        )

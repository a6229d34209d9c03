"""Speed of the compiled checker and of OMPL against the reference, printed side by side.

Targets: one pose's check through OMPL's callback <= 2 us; a batch >= 10 million
poses/s (numpy: about 2 million); ``shortest`` >= 50x faster than OMPL BIT* reaching the
same length with the same kind of checker (both compiled kernels equal to the numpy path).
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import numpy as np
import pytest
from ompl import base as ob

from harness.core.checker import FastChecker
from harness.core.collision import clearance
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points
from planners.grid import ShortestPlanner
from planners.sampling._ompl_adapter import _CountingValidity, _state_space, run_ompl
from planners.sampling.ompl_planner import DEFAULT_SAFETY_CM

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BATCH = 1_000_000
# "The same length": within the 0.1 % that the issue quotes for BIT* plus simplification,
# and within the 0.01 cm to which the reference's length is stable.
SAME_LENGTH_PERCENT = 0.1
SAME_LENGTH_CM = 0.01
# BIT* runs with these budgets [s] until one reaches the length (each run starts afresh).
BIT_STAR_LADDER_S = (0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.8, 1.6)
BIT_STAR_SEEDS = 5
NUMPY_BATCH = 100_000  # numpy is slow on polygons; its rate is per pose all the same


@pytest.fixture(scope="module", params=["case1", "shapes"])
def scenario(request):
    return load_scenario(SCENARIOS / f"{request.param}.toml")


def _report(capsys, text: str) -> None:
    with capsys.disabled():
        print(f"\n    {text}")


@pytest.mark.parametrize("space", ["tip", "joint"])
def test_single_pose_through_ompl_callback(benchmark, scenario, space: str, capsys) -> None:
    # OMPL's SpaceInformation.isValid calls our Python callable, which calls the kernel.
    rv = _state_space(scenario, space)
    si = ob.SpaceInformation(rv)
    validity = _CountingValidity(space, FastChecker.from_scenario(scenario))
    si.setStateValidityChecker(validity.valid)
    si.setup()
    state = rv.allocState()
    state[0], state[1] = (10.0, 30.0) if space == "tip" else (1.0, -0.5)
    benchmark(si.isValid, state)
    assert validity.calls > 0
    _report(capsys, f"one {space} pose via OMPL: {benchmark.stats.stats.median * 1e6:.2f} us")


def _random_poses(scenario, space: str) -> np.ndarray:
    rng = np.random.default_rng(0)
    if space == "tip":
        (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    else:
        (x0, x1), (y0, y1) = scenario.arm.shoulder_limits, scenario.arm.elbow_limits
    return rng.uniform([x0, y0], [x1, y1], (BATCH, 2))


@pytest.mark.parametrize("space", ["tip", "joint"])
def test_batch_1m_poses_fastcheck(benchmark, scenario, space: str, capsys) -> None:
    checker = FastChecker.from_scenario(scenario)
    poses = _random_poses(scenario, space)
    check = checker.tip_valid if space == "tip" else checker.joint_valid
    check(poses[:10])
    ok = benchmark(check, poses)
    assert 0 < ok.sum() < BATCH
    rate = BATCH / benchmark.stats.stats.median / 1e6
    _report(capsys, f"compiled checker {space} batch: {rate:.1f} million poses/s")


@pytest.mark.parametrize("space", ["tip", "joint"])
def test_batch_100k_poses_numpy(benchmark, scenario, space: str, capsys) -> None:
    poses = _random_poses(scenario, space)[:NUMPY_BATCH]

    def numpy_valid(p: np.ndarray) -> np.ndarray:
        if space == "tip":
            return classify_points(scenario, p).classes == PointClass.ACCEPTABLE
        c = clearance(scenario.arm, scenario.obstacles, p).min(axis=1)
        return scenario.arm.within_limits(p) & (c > 0.0)

    benchmark.pedantic(numpy_valid, args=(poses,), rounds=5, iterations=1)
    rate = NUMPY_BATCH / benchmark.stats.stats.median / 1e6
    _report(capsys, f"numpy {space} batch: {rate:.2f} million poses/s")


def _bit_star_times(
    scenario, targets_cm: tuple[float, ...], seed: int
) -> list[tuple[float, float]]:
    """Time [s] BIT* needs to reach each target length: with and without simplification.

    With: the smallest budget of the ladder whose path, once simplified, is no longer than
    the target, plus that simplification's time. Without: the first history point of the
    runs at or below the target. inf where the ladder's last budget does not reach it.
    """
    simplified = [math.inf] * len(targets_cm)
    raw = [math.inf] * len(targets_cm)
    for budget in BIT_STAR_LADDER_S:
        run = run_ompl(
            scenario, planner="bit_star", space="tip", resolution_cm=0.1,
            budget_s=budget, seed=seed, simplify=True, safety_cm=DEFAULT_SAFETY_CM,
        )  # fmt: skip
        length = _length(run.vertices) if run.solved else math.inf
        for k, target in enumerate(targets_cm):
            first = next((t for t, best in run.history if best <= target), math.inf)
            raw[k] = min(raw[k], first)
            if length <= target and math.isinf(simplified[k]):
                simplified[k] = run.solve_time_s + run.simplification_time_s
        if all(math.isfinite(t) for t in simplified):
            break
    return list(zip(simplified, raw, strict=True))


def _length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


@pytest.mark.parametrize("case_name", ["case1", "case2"])
def test_shortest_against_bit_star_to_the_same_length(benchmark, case_name: str, capsys) -> None:
    scenario = load_scenario(SCENARIOS / f"{case_name}.toml")
    planner = ShortestPlanner("shortest", safety_cm=DEFAULT_SAFETY_CM)  # the same free set
    ref = planner.solve(scenario, budget_s=60.0, seed=0)  # compiles and warms the caches
    ref_len = _length(ref.path.xy)
    targets = (ref_len * (1.0 + SAME_LENGTH_PERCENT / 100.0), ref_len + SAME_LENGTH_CM)
    benchmark.pedantic(
        planner.solve, args=(scenario,), kwargs={"budget_s": 60.0, "seed": 0}, rounds=15
    )
    shortest_s = benchmark.stats.stats.median
    runs = [_bit_star_times(scenario, targets, s) for s in range(BIT_STAR_SEEDS)]
    lines = [
        f"{case_name}: shortest {ref_len:.4f} cm, median {shortest_s * 1e3:.1f} ms (15 runs); "
        f"BIT* in tip space on the checker, 0.1 cm motion steps, median of {BIT_STAR_SEEDS} "
        f"seeds, inf = not within {BIT_STAR_LADDER_S[-1]:g} s:"
    ]
    for k, (label, target) in enumerate(
        zip((f"+{SAME_LENGTH_PERCENT:g} %", f"+{SAME_LENGTH_CM:g} cm"), targets, strict=True)
    ):
        simplified = statistics.median(r[k][0] for r in runs)
        raw = statistics.median(r[k][1] for r in runs)
        benchmark.extra_info[f"bit_star_simplified_s_{k}"] = simplified
        benchmark.extra_info[f"bit_star_raw_s_{k}"] = raw
        lines.append(
            f"  to {target:.4f} cm ({label}): {simplified * 1e3:.0f} ms with simplification "
            f"(ratio {simplified / shortest_s:.1f}x), {raw * 1e3:.0f} ms without "
            f"(ratio {raw / shortest_s:.1f}x)"
        )
    benchmark.extra_info["shortest_median_s"] = shortest_s
    _report(capsys, "\n    ".join(lines))

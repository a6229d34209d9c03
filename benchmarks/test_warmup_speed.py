"""First-run and warm planning times: numba's warm-up, cold and cached, and the solves after it.

Each round is a fresh process (``NUMBA_CACHE_DIR`` empty for the cold figure, filled for the
cached one) that times :func:`planners.warmup.warm_kernels` for the ``shortest`` planner,
then case1's first solve in the process and the median of five more. The benchmark's own
time is the whole process; the figures inside it are printed at the end of `make benchmark`
("first-run and warm planning times") and stored in each benchmark's extra_info. No targets.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
STEADY_SOLVES = 5

_PROBE = """
import json, statistics, sys, time
t0 = time.perf_counter()
from harness.core.scenario_file import load_scenario
from planners.warmup import warm_kernels
from planners import build_planner
scenario = load_scenario(sys.argv[1])
planner = build_planner(scenario, "shortest")
imports_s = time.perf_counter() - t0
warm = warm_kernels([planner.kind])

def solve():
    t = time.perf_counter()
    planner.solve(scenario, budget_s=planner.budget_s, seed=0)
    return time.perf_counter() - t

first_s = solve()
steady_s = statistics.median(solve() for _ in range(int(sys.argv[2])))
print(json.dumps({"imports_s": imports_s, "warm_s": warm.time_s, "groups": warm.groups,
                  "first_solve_s": first_s, "steady_solve_s": steady_s}))
"""


def _probe(cache: Path) -> dict[str, Any]:
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, str(SCENARIOS / "case1.toml"), str(STEADY_SOLVES)],
        cwd=ROOT,
        env={**os.environ, "NUMBA_CACHE_DIR": str(cache)},
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def _record(benchmark: Any, label: str, found: list[dict[str, Any]]) -> None:
    """Medians of the rounds' inner figures, in extra_info and in one printed sentence."""
    keys = ("imports_s", "warm_s", "first_solve_s", "steady_solve_s")
    med = {k: statistics.median(f[k] for f in found) for k in keys}
    benchmark.extra_info.update({k: round(v, 4) for k, v in med.items()})
    benchmark.extra_info["figure"] = (
        f"{label}: warm_kernels {1e3 * med['warm_s']:.0f} ms, then case1/shortest first "
        f"solve {1e3 * med['first_solve_s']:.0f} ms, steady {1e3 * med['steady_solve_s']:.0f} ms "
        f"(median of {len(found)} processes; imports {1e3 * med['imports_s']:.0f} ms)"
    )
    assert all(f["groups"] == ["grid"] for f in found)


def test_warm_kernels_cold(benchmark, tmp_path_factory: pytest.TempPathFactory) -> None:
    found: list[dict[str, Any]] = []

    def fresh() -> tuple[tuple[Path], dict[str, Any]]:
        return (tmp_path_factory.mktemp("numba-cold"),), {}

    benchmark.pedantic(lambda cache: found.append(_probe(cache)), setup=fresh, rounds=2)
    _record(benchmark, "cold (empty NUMBA_CACHE_DIR)", found)


def test_warm_kernels_cached(benchmark, tmp_path_factory: pytest.TempPathFactory) -> None:
    cache = tmp_path_factory.mktemp("numba-cached")
    _probe(cache)  # fills the cache
    found: list[dict[str, Any]] = []
    benchmark.pedantic(lambda: found.append(_probe(cache)), rounds=3)
    _record(benchmark, "cached (compiled kernels on disk)", found)


def test_shortest_solve_after_warm_up(benchmark) -> None:
    from harness.core.scenario_file import load_scenario
    from planners import build_planner
    from planners.warmup import warm_kernels

    scenario = load_scenario(SCENARIOS / "case1.toml")
    planner = build_planner(scenario, "shortest")
    warm_kernels([planner.kind])
    solution = benchmark(planner.solve, scenario, budget_s=planner.budget_s, seed=0)
    assert solution.path.xy.shape[1] == 2

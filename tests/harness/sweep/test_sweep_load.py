"""Work budgets make a sweep's rows independent of the machine's load: the same small suite on
an idle machine and beside two busy processes gives the same rows, apart from the columns
that depend on when and where a run ran."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from harness.sweep.engine import run_sweep
from harness.sweep.storage import VOLATILE, read_runs
from tests.harness.sweep.suites import write_suite

pytest.importorskip("distributed")

# Wall clocks far beyond these runs (the planners stop on their work budgets), one planner
# starved of checks so that a work budget ends its runs, and an anytime OMPL planner, which
# without a check budget would refine until its clock ran out.
PLANNERS = """[planners.astar]
kind = "astar"
budget_s = 30
budget_checks = 1_000_000
[planners.theta_star]
kind = "theta_star"
budget_s = 30
budget_checks = 5_000_000
[planners.rrt_star]
kind = "ompl"
planner = "rrt_star"
budget_s = 30
budget_checks = 3000
seeds = 2
[planners.starved]
kind = "astar"
budget_s = 30
budget_checks = 1000
"""
HOGS = 2


def _rows(out: Path) -> list[dict[str, object]]:
    """The rows without the columns of :data:`VOLATILE`, NaN made comparable."""
    rows = read_runs(out).to_pylist()
    return [
        {
            k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
            for k, v in r.items()
            if k not in VOLATILE
        }
        for r in rows
    ]


def _sweep(suite: Path, out: Path) -> list[dict[str, object]]:
    summary = run_sweep(suite, out, workers=2, stream=None)
    assert summary.total == summary.ran == 2 * (1 + 1 + 2 + 1)
    return _rows(out)


def test_a_suite_on_work_budgets_gives_the_same_rows_idle_and_under_load(tmp_path: Path) -> None:
    suite = write_suite(tmp_path / "load.toml", "load", 31, {"open": 1, "sparse": 1}, PLANNERS)
    idle = _sweep(suite, tmp_path / "idle")
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(HOGS)]
    try:
        loaded = _sweep(suite, tmp_path / "loaded")
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert loaded == idle
    by_planner: dict[str, list[dict[str, object]]] = {}
    for row in idle:
        by_planner.setdefault(str(row["planner"]), []).append(row)
    # The rows are worth comparing: the grid planners succeed everywhere, the starved one
    # stops on its work budget and says so.
    assert all(r["success"] for r in by_planner["astar"] + by_planner["theta_star"])
    assert all(r["budget_ended"] == "" for r in by_planner["astar"])
    assert {(r["failure_reason"], r["budget_ended"]) for r in by_planner["starved"]} == {
        ("no_path_budget", "work")
    }
    assert all(r["budget_checks"] == 1000 for r in by_planner["starved"])
    assert any(r["success"] for r in by_planner["rrt_star"])

"""The sweep report: intervals against scipy, the summary against plain loops, the files."""

from __future__ import annotations

import csv
import json
import math
import statistics

import numpy as np
import pytest

from harness.cli import main
from harness.families import generate_scenario, load_suite
from harness.report import summarise, wilson_interval, worst_runs
from harness.sweep import _write_part

SUITE = """format = 1
name = "rep"
seed = 9
[families.open]
count = 4
[planners.line]
kind = "line"
samples = 51
[planners.other]
kind = "line"
samples = 31
"""


@pytest.mark.parametrize(("k", "n"), [(0, 1), (3, 10), (10, 10), (57, 200), (1, 3)])
def test_the_wilson_interval_equals_scipys(k, n) -> None:
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)


def _rows(n: int = 60) -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    for i in range(n):
        ok = bool(rng.random() < 0.7)
        rows.append(
            {
                "run_id": f"open_{i % 4:05d}/{'line' if i % 2 else 'other'}/{i}",
                "suite": "rep",
                "scenario": f"open_{i % 4:05d}",
                "planner": "line" if i % 2 else "other",
                "seed": i,
                "family": "open",
                "clutter": float(rng.uniform(0, 0.1)),
                "path_exists": bool(rng.random() < 0.9),
                "success": ok,
                "failure_reason": "" if ok else str(rng.choice(["timeout", "path_rejected"])),
                "gap_pct": float(rng.uniform(0, 5)) if ok else float("nan"),
                "planning_time_s": float(rng.uniform(0.001, 0.1)),
            }
        )
    return rows


def _percentile(values: list[float], q: float) -> float:
    v = sorted(values)
    pos = (len(v) - 1) * q / 100.0
    lo = int(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def test_the_summary_equals_plain_loops() -> None:
    rows = _rows()
    for s in summarise(rows):
        mine = [r for r in rows if r["planner"] == s.planner]
        solvable = [r for r in mine if r["path_exists"]]
        assert s.runs == len(solvable)
        assert s.successes == sum(r["success"] for r in solvable)
        assert (s.ci_low, s.ci_high) == wilson_interval(s.successes, s.runs)
        assert s.median_gap_pct == pytest.approx(
            statistics.median(r["gap_pct"] for r in mine if r["success"])
        )
        times = [r["planning_time_s"] for r in mine]
        assert s.median_time_s == pytest.approx(statistics.median(times))
        assert s.p90_time_s == pytest.approx(_percentile(times, 90))
        fails: dict[str, int] = {}
        for r in mine:
            if not r["success"]:
                fails[r["failure_reason"]] = fails.get(r["failure_reason"], 0) + 1
        assert s.failures == fails


def test_worst_runs_put_failures_with_a_path_first_then_the_largest_gaps() -> None:
    rows = _rows()
    for name in ("line", "other"):
        worst = [r for r in worst_runs(rows, per_planner=3) if r["planner"] == name]
        failed = [r for r in rows if r["planner"] == name and r["path_exists"] and not r["success"]]
        if len(failed) >= 3:
            assert all(not r["success"] and r["path_exists"] for r in worst)
            top = sorted(failed, key=lambda r: -r["clutter"])[:3]
            assert [r["run_id"] for r in worst] == [r["run_id"] for r in top]


def test_the_report_writes_its_table_and_figures(tmp_path, capsys) -> None:
    suite_file = tmp_path / "suite.toml"
    suite_file.write_text(SUITE, encoding="utf-8")
    suite = load_suite(suite_file)
    sweep = tmp_path / "sweep"
    (sweep / "scenarios").mkdir(parents=True)
    for i in range(4):
        g = generate_scenario(suite, "open", i, reference=False)
        (sweep / "scenarios" / f"{g.name}.toml").write_text(g.toml, encoding="utf-8")
    (sweep / "sweep.json").write_text(json.dumps({"suite": "rep"}), encoding="utf-8")
    rows = _rows()
    _write_part(sweep / "runs", "part-0.parquet", rows)
    out = tmp_path / "report"
    assert main(["report", str(sweep), "--out", str(out)]) == 0
    for name in ("success_vs_clutter", "gap_boxplot", "performance_profile", "worst_cases"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (out / "summary.csv").open() as fh:
        table = {r["planner"]: r for r in csv.DictReader(fh)}
    for s in summarise(rows):
        assert int(table[s.planner]["successes"]) == s.successes
        assert float(table[s.planner]["success_rate"]) == pytest.approx(s.success_rate)
    md = (out / "summary.md").read_text()
    assert "| line |" in md and "| other |" in md and "60 runs" in md


def test_a_report_of_a_folder_without_a_sweep_is_refused(tmp_path, capsys) -> None:
    code = main(["report", str(tmp_path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code != 0 and "holds no sweep" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_no_runs_have_no_interval() -> None:
    assert all(math.isnan(v) for v in wilson_interval(0, 0))

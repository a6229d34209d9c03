"""The report's anytime convergence: its quantiles against a plain loop, the figure, and the
report with and without anytime histories, planning nothing."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from harness.cli import main
from harness.sweep.report import (
    anytime_convergence_figure,
    convergence_quantiles,
    convergence_times,
)
from tests.harness.sweep.test_report import _report_folder, _rows

#: An infinite gap, as a finite number larger than any gap, for numpy's own quantile.
HUGE = 1e300


def _run(planner: str, scene: int, history: list[tuple[float, float]], **kw: object) -> dict:
    ref = 30.0 + scene
    return {
        "planner": planner,
        "scenario": f"open_{scene:05d}",
        "path_exists": True,
        "reference_length_cm": ref,
        "success": bool(history),
        "planning_time_s": history[-1][0] + 0.05 if history else 0.5,
        "history_time_s": [t for t, _ in history],
        "history_length_cm": [ref * (1 + g / 100) for _, g in history],
        **kw,
    }


def _synthetic() -> list[dict]:
    """Anytime planner "a" (8 runs, three failed), "b" (4 runs, the
    halves solved at different times), "line" (no history), and runs that do not count."""
    rng = np.random.default_rng(3)
    rows = []
    for k in range(5):
        t = np.sort(rng.uniform(0.002, 0.8, size=rng.integers(1, 6)))
        gaps = np.sort(rng.uniform(0.0, 12.0, size=t.size))[::-1]
        rows.append(_run("a", k, list(zip(t.tolist(), gaps.tolist(), strict=True))))
    rows += [_run("a", 5, []), _run("a", 6, [])]  # failed: no history
    rows.append(_run("a", 4, [(0.001, 0.5)], success=False))  # failed after a path: no solution
    rows[0]["planning_time_s"] = 2.0  # the largest planning time ends the grid
    rows += [
        _run("b", 0, [(0.01, 4.0), (0.1, 1.0)]),
        _run("b", 1, [(0.02, 3.0)]),
        _run("b", 2, [(0.3, 2.0), (0.4, 0.5)]),
        _run("b", 3, [(0.5, 6.0)]),
        _run("line", 0, [], success=True, planning_time_s=5.0),
        # Neither counts: a problem without a path, a reference unknown.
        _run("a", 7, [(0.0001, 1.0)], path_exists=False),
        _run("b", 8, [(0.0001, 1.0)], reference_length_cm=math.nan),
    ]
    return rows


def _brute_force(rows: list[dict], times: np.ndarray) -> dict[str, list[np.ndarray]]:
    """The quartiles by a loop over planners, times and runs, with numpy's quantile."""
    anytime = {r["planner"] for r in rows if r["history_time_s"]}
    out: dict[str, list[np.ndarray]] = {}
    for name in sorted(anytime):
        runs = [
            r for r in rows
            if r["planner"] == name and r["path_exists"] and math.isfinite(r["reference_length_cm"])
        ]  # fmt: skip
        curves = [np.zeros(len(times)) for _ in range(3)]
        for j, t in enumerate(times):
            gaps = []
            for r in runs:
                best = HUGE
                for ht, length in zip(r["history_time_s"], r["history_length_cm"], strict=True):
                    if ht <= t and r["success"]:
                        best = 100.0 * (length / r["reference_length_cm"] - 1.0)
                gaps.append(best)
            for curve, q in zip(curves, (25, 50, 75), strict=True):
                v = float(np.percentile(gaps, q))
                curve[j] = math.inf if v > 1e200 else v
        out[name] = curves
    return out


def test_the_convergence_quantiles_equal_a_loop_over_runs_and_times() -> None:
    rows = _synthetic()
    times = convergence_times(rows, points=300)
    counted = [r for r in rows if r["planner"] != "line" and r["scenario"] < "open_00007"]
    assert times[0] == pytest.approx(min(r["history_time_s"][0] for r in counted if r["success"]))
    assert times[-1] == pytest.approx(2.0)
    assert np.all(np.diff(np.log(times)) == pytest.approx(np.log(times[1] / times[0])))
    # At a history's own times too, where "at or before" is decided by equality.
    times = np.union1d(times, [t for r in rows for t in r["history_time_s"]])
    got = convergence_quantiles(rows, times)
    want = _brute_force(rows, times)
    assert sorted(got) == sorted(want) == ["a", "b"]  # the line has no history
    assert (got["a"].runs, got["b"].runs) == (8, 4)
    for name, (q25, median, q75) in want.items():
        np.testing.assert_allclose(got[name].q25, q25, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got[name].median, median, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got[name].q75, q75, rtol=1e-12, atol=1e-12)
    # "b": two of four runs solved is no median yet, three is one.
    b = got["b"]
    assert math.isinf(b.median[np.searchsorted(times, 0.25)])
    assert b.median[np.searchsorted(times, 0.35)] == pytest.approx((2.0 + 3.0) / 2)
    # "a": three of eight runs never solve, so its third quartile never exists.
    assert np.isinf(got["a"].q75).all() and np.isfinite(got["a"].median[-1])


def test_the_figure_draws_each_planners_median_and_band() -> None:
    rows = _synthetic()
    times = convergence_times(rows)
    bands = convergence_quantiles(rows, times)
    fig = anytime_convergence_figure(rows)
    panels = {ax.get_title(): ax for ax in fig.axes if ax.get_title()}
    assert set(panels) == {"a (8 runs)", "b (4 runs)"}
    for name, ax in (("a", panels["a (8 runs)"]), ("b", panels["b (4 runs)"])):
        assert ax.get_xscale() == "log"
        (median,) = [line for line in ax.get_lines() if line.get_label() == "median"]
        want = np.where(np.isfinite(bands[name].median), bands[name].median, np.nan)
        np.testing.assert_array_equal(median.get_xdata(), times)
        np.testing.assert_array_equal(median.get_ydata(), want)
        assert len(ax.collections) == 1  # the quartile band
    assert "[s]" in panels["b (4 runs)"].get_xlabel()


def test_a_sweep_without_histories_gets_a_figure_saying_so() -> None:
    rows = [r for r in _synthetic() if r["planner"] == "line"]
    assert convergence_quantiles(rows, convergence_times(rows)) == {}
    fig = anytime_convergence_figure(rows)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any("no run of this sweep stored an anytime history" in t for t in texts)


@pytest.mark.parametrize("anytime", [False, True])
def test_the_report_draws_the_convergence_from_the_stored_rows_only(
    tmp_path, monkeypatch, anytime: bool
) -> None:
    rows = _rows()
    if anytime:  # "other" becomes an anytime planner, its histories in the rows
        for i, r in enumerate(rows):
            r["reference_length_cm"] = 25.0
            if r["planner"] == "other" and r["success"]:
                r["history_time_s"] = [0.001 * (1 + i % 3), 0.01]
                r["history_length_cm"] = [27.0, 25.0 * (1 + r["gap_pct"] / 100)]
    sweep = _report_folder(tmp_path, rows)
    for name in ("planners", "ompl"):
        monkeypatch.setitem(sys.modules, name, None)
    out = tmp_path / "report"
    assert main(["report", str(sweep), "--out", str(out)]) == 0
    assert (out / "anytime_convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "median gap against time, quartile bands" in (out / "index.html").read_text()
    assert (convergence_quantiles(rows, convergence_times(rows)) != {}) == anytime

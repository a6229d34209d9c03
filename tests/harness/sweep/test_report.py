"""The sweep report: intervals against scipy, the summary against plain loops, the files."""

from __future__ import annotations

import csv
import json
import math
import statistics
import sys

import numpy as np
import pytest

from harness.cli import main
from harness.sweep.generator import generate_scenario
from harness.sweep.report import (
    reference_check,
    summarise,
    wilson_interval,
    worst_cases_figure,
    worst_runs,
)
from harness.sweep.storage import SWEEP_FORMAT, path_of, stored_path, write_part
from harness.sweep.suite import load_suite
from tests.harness.sweep.suites import LINE, write_suite

PLANNERS = LINE + 'samples = 51\n[planners.other]\nkind = "line"\nsamples = 31\n'


@pytest.mark.parametrize(("k", "n"), [(0, 1), (3, 10), (10, 10), (57, 200), (1, 3)])
def test_the_wilson_interval_equals_scipys(k, n) -> None:
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)


def _a_path(rng: np.random.Generator) -> np.ndarray:
    """A tip path of a few bends [cm]."""
    steps = rng.uniform(-5, 5, size=(rng.integers(2, 8), 2))
    return np.cumsum(steps, axis=0) + np.array([20.0, 20.0])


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
                "path_xy_cm": stored_path(_a_path(rng)) if ok else [],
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
    write_suite(suite_file, "rep", 9, {"open": 4}, PLANNERS)
    suite = load_suite(suite_file)
    sweep = tmp_path / "sweep"
    (sweep / "scenarios").mkdir(parents=True)
    for i in range(4):
        g = generate_scenario(suite, "open", i, reference=False)
        (sweep / "scenarios" / f"{g.name}.toml").write_text(g.toml, encoding="utf-8")
    manifest = json.dumps({"suite": "rep", "format": SWEEP_FORMAT})
    (sweep / "sweep.json").write_text(manifest, encoding="utf-8")
    rows = _rows()
    write_part(sweep / "runs", "part-0.parquet", rows)
    out = tmp_path / "report"
    assert main(["report", str(sweep), "--out", str(out)]) == 0
    for name in (
        "success_vs_clutter", "gap_vs_clutter", "gap_boxplot", "performance_profile", "worst_cases",
    ):  # fmt: skip
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (out / "summary.csv").open() as fh:
        table = {r["planner"]: r for r in csv.DictReader(fh)}
    for s in summarise(rows):
        assert int(table[s.planner]["successes"]) == s.successes
        assert float(table[s.planner]["success_rate"]) == pytest.approx(s.success_rate)
    md = (out / "summary.md").read_text()
    assert "| line |" in md and "| other |" in md and "60 runs" in md


def _report_folder(tmp_path, rows) -> object:
    suite = load_suite(write_suite(tmp_path / "rep.toml", "rep", 3, {"open": 4}, PLANNERS))
    sweep = tmp_path / "sweep"
    (sweep / "scenarios").mkdir(parents=True)
    for i in range(4):
        g = generate_scenario(suite, "open", i, reference=False)
        (sweep / "scenarios" / f"{g.name}.toml").write_text(g.toml, encoding="utf-8")
    (sweep / "sweep.json").write_text(
        json.dumps({"suite": "rep", "format": SWEEP_FORMAT}), encoding="utf-8"
    )
    write_part(sweep / "runs", "part-0.parquet", rows)
    return sweep


def test_the_report_draws_the_stored_paths_and_plans_nothing(tmp_path, monkeypatch) -> None:
    rows = _rows()
    sweep = _report_folder(tmp_path, rows)
    # No planner, no OMPL: the issue's report failed so, as it planned the worst cases again.
    for name in ("planners", "ompl"):
        monkeypatch.setitem(sys.modules, name, None)
    assert main(["report", str(sweep), "--out", str(tmp_path / "report")]) == 0
    fig = worst_cases_figure(sweep, rows)
    drawn = [
        (ax.get_title(), line.get_xydata())
        for ax in fig.axes
        for line in ax.get_lines()
        if len(line.get_xydata()) > 1
    ]
    for row in worst_runs(rows):
        if row["success"]:
            path = path_of(row)
            title = f"{row['planner']}: {row['scenario']} seed {row['seed']}"
            assert any(t.startswith(title) and np.array_equal(xy, path) for t, xy in drawn)


@pytest.mark.parametrize("old", [1, 2])  # no paths; paths but no histories
def test_a_report_of_a_sweep_of_another_format_is_refused_naming_both(
    tmp_path, capsys, old: int
) -> None:
    sweep = _report_folder(tmp_path, _rows())
    manifest = json.dumps({"suite": "rep", "format": old})
    (sweep / "sweep.json").write_text(manifest, encoding="utf-8")
    code = main(["report", str(sweep), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code != 0 and f"format {old}," in err and "format 3 " in err
    assert not (tmp_path / "out").exists()


def test_a_report_of_a_folder_without_a_sweep_is_refused(tmp_path, capsys) -> None:
    code = main(["report", str(tmp_path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code != 0 and "holds no sweep" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_no_runs_have_no_interval() -> None:
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def _run(scene: str, planner: str, **fields) -> dict:
    """One sweep row of a scene that has a path of reference length 30 cm."""
    kind = "shortest" if planner == "shortest" else "line"
    row = {
        "run_id": f"{scene}/{planner}/0", "suite": "rep", "scenario": scene, "family": "open",
        "planner": planner, "planner_kind": kind, "seed": 0, "success": True,
        "failure_reason": "", "path_exists": True, "reference_length_cm": 30.0,
        "length_cm": 30.0, "clutter": 0.0, "gap_pct": 0.0, "planning_time_s": 0.01,
    }  # fmt: skip
    row.update(fields)
    return row


def _check_rows() -> list[dict]:
    """Hand-made rows, one scene per case of the reference check."""
    return [
        # Shorter than the scenario file's reference by 0.02 cm: listed.
        _run("open_00000", "shortest"),
        _run("open_00000", "line", length_cm=29.98),
        # Shorter by 0.005 cm: within the tolerance, not listed.
        _run("open_00001", "shortest"),
        _run("open_00001", "line", length_cm=29.995),
        # Successes where the scenario file says there is no path: both listed, the sweep's
        # reference run too (it is checked against the file).
        _run("open_00002", "shortest", path_exists=False, reference_length_cm=math.nan),
        _run("open_00002", "line", path_exists=False, reference_length_cm=math.nan),
        # A success where the sweep's own reference run found no path: listed.
        _run("open_00003", "shortest", success=False, failure_reason="no_path_disconnected",
             length_cm=math.nan),
        _run("open_00003", "line"),
        # Shorter than the sweep's reference run (31 cm) by 0.02 cm, equal to the file's.
        _run("open_00004", "shortest", length_cm=31.0, reference_length_cm=30.98),
        _run("open_00004", "line", length_cm=30.98, reference_length_cm=30.98),
        # A failed run beats nothing.
        _run("open_00005", "line", success=False, length_cm=math.nan, path_exists=False),
    ]  # fmt: skip


def test_the_reference_check_lists_the_runs_that_beat_the_reference() -> None:
    found = reference_check(_check_rows(), reasons={"open_00002": "disconnected"})
    got = [(i.scene, i.planner, i.problem, i.reference) for i in found]
    assert got == [
        ("open_00000", "line", "shorter", "scenario file + shortest run"),
        ("open_00002", "line", "no path", "scenario file"),
        ("open_00002", "shortest", "no path", "scenario file"),
        ("open_00003", "line", "no path", "shortest run"),
        ("open_00004", "line", "shorter", "shortest run"),
    ]
    shorter = found[0]
    assert shorter.length_cm == 29.98 and shorter.reference_length_cm == 30.0
    assert shorter.difference_cm == pytest.approx(0.02)
    assert found[1].reference_reason == "disconnected" and math.isnan(found[1].difference_cm)
    assert found[2].reference_reason == "disconnected"
    assert found[3].reference_reason == "no_path_disconnected"
    assert found[4].reference_length_cm == 31.0


def test_the_reference_check_tolerance_and_unknown_verdicts() -> None:
    rows = _check_rows()
    # A looser tolerance drops the 0.02 cm cases; the no-path ones stay.
    loose = reference_check(rows, tolerance_cm=0.03)
    assert {i.problem for i in loose} == {"no path"}
    # A scene generated without a reference has no verdict to check against.
    unknown = reference_check(rows, reasons={"open_00002": None})
    assert not [i for i in unknown if i.scene == "open_00002"]
    # A reference run that timed out is no "no path", but the success is still listed.
    timed_out = [_run("s", "shortest", success=False, failure_reason="timeout"), _run("s", "line")]
    (issue,) = reference_check(timed_out)
    assert issue.problem == "reference failed" and issue.reference_reason == "timeout"


def test_the_report_command_writes_and_prints_the_reference_check(tmp_path, capsys) -> None:
    suite_file = tmp_path / "suite.toml"
    write_suite(
        suite_file, "rep", 9, {"open": 4}, PLANNERS + '[planners.shortest]\nkind = "shortest"\n'
    )
    suite = load_suite(suite_file)
    sweep = tmp_path / "sweep"
    (sweep / "scenarios").mkdir(parents=True)
    rows = _check_rows()
    for i in range(6):
        g = generate_scenario(suite, "open", i, reference=False)
        text = g.toml.replace('reference_planner = "none"', 'reference_planner = "shortest"')
        if i == 2:
            text = text.replace('no_path_reason = "unknown"', 'no_path_reason = "disconnected"')
        (sweep / "scenarios" / f"{g.name}.toml").write_text(text, encoding="utf-8")
    manifest = json.dumps({"suite": "rep", "format": SWEEP_FORMAT})
    (sweep / "sweep.json").write_text(manifest, encoding="utf-8")
    write_part(sweep / "runs", "part-0.parquet", rows)
    out = tmp_path / "report"
    assert main(["report", str(sweep), "--out", str(out)]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    line = (
        f"reference check: 4 scenes where a planner beats the reference "
        f"(5 rows; {out / 'reference_check.md'})"
    )
    assert printed[-1] == line
    md = (out / "reference_check.md").read_text(encoding="utf-8")
    assert "\nreference check: 4 scenes where a planner beats the reference (5 rows)\n" in md
    assert "| open_00000 | open | line | 0 | shorter | scenario file + shortest run | 29.9800 | " \
        "30.0000 | 0.0200 |" in md  # fmt: skip
    assert (
        "| open_00002 | open | line | 0 | no path | scenario file | 30.0000 | disconnected |" in md
    )
    assert "open_00001" not in md
    with (out / "reference_check.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert [(r["scene"], r["planner"], r["problem"]) for r in table] == [
        (i.scene, i.planner, i.problem)
        for i in reference_check(rows, reasons={"open_00002": "disconnected"})
    ]
    assert float(table[0]["difference_cm"]) == pytest.approx(0.02)


def test_success_against_clutter_draws_the_counts_of_a_small_sweep() -> None:
    """0 of 3, 10 of 10 and 0 of 12 put a Wilson end a rounding error past the rate itself:
    matplotlib refuses a negative error bar, and the issue's 12-scene report crashed."""
    from harness.sweep.report import success_vs_clutter_figure

    counts = [(0, 3), (10, 10), (0, 12), (5, 12)]
    rows = [
        {"planner": f"{k} of {n}", "path_exists": True, "clutter": i / n, "success": i < k}
        for k, n in counts
        for i in range(n)
    ]
    fig = success_vs_clutter_figure(rows, bins=1)  # one bin: each planner's k of n
    bars = fig.axes[0].containers
    assert len(bars) == len(counts)
    for (k, n), bar in zip(counts, bars, strict=True):
        np.testing.assert_allclose(np.asarray(bar.lines[0].get_ydata(), float), [100 * k / n])


def test_the_report_writes_the_paired_comparisons_and_the_dolan_more_profiles(tmp_path) -> None:
    from harness.sweep.report import dolan_more_figure
    from harness.sweep.stats import paired_comparisons, per_problem, performance_profile

    rows = _rows()
    for r in rows:
        r["collision_checks"] = 100 + r["seed"]
        r["scenario"] = f"open_{(r['seed'] // 2) % 4:05d}"  # both planners on every scene
    sweep = _report_folder(tmp_path, rows)
    out = tmp_path / "report"
    assert main(["report", str(sweep), "--out", str(out)]) == 0
    with (out / "pairwise_gap.csv").open() as fh:
        table = list(csv.DictReader(fh))
    expected = paired_comparisons(rows)
    assert [(t["a"], t["b"], int(t["problems"])) for t in table] == [
        (c.a, c.b, c.problems) for c in expected
    ]
    assert [float(t["p_holm"]) for t in table] == [c.p_holm for c in expected]
    md = (out / "pairwise_gap.md").read_text(encoding="utf-8")
    assert "| other | - |" in md and "| line |" in md
    assert all(c.problems > 0 for c in expected)
    assert (out / "performance_profiles_dolan_more.png").read_bytes()[:4] == b"\x89PNG"
    with (out / "summary.csv").open() as fh:
        summary = {r["planner"]: r for r in csv.DictReader(fh)}
    for s in summarise(rows):
        assert float(summary[s.planner]["gap_ci_low"]) <= s.median_gap_pct
        assert s.median_gap_pct <= float(summary[s.planner]["gap_ci_high"])
        assert float(summary[s.planner]["median_checks"]) == statistics.median(
            r["collision_checks"] for r in rows if r["planner"] == s.planner
        )
    # The checks panel draws each planner's profile over the scenes with a path.
    fig = dolan_more_figure(rows)
    problems = sorted({r["scenario"] for r in rows if r["path_exists"]})
    checks = {p: {s: max(v, 1.0) for s, v in by.items()} for p, by in per_problem(
        rows, "collision_checks").items()}  # fmt: skip
    lines = {line.get_label(): line for line in fig.axes[2].get_lines()}
    for name, line in lines.items():
        taus = np.asarray(line.get_xdata(), float)
        want = performance_profile(checks, problems, taus)[name]
        np.testing.assert_allclose(np.asarray(line.get_ydata(), float), 100 * want)


#: Planners of four families, as a sweep's rows name them: (name, kind, options).
FACETED = (
    ("shortest", "shortest", {}),
    ("astar", "astar", {}),
    ("ompl_rrt_connect_tip", "ompl", {"planner": "rrt_connect", "space": "tip"}),
    ("ompl_bit_star_tip", "ompl", {"planner": "bit_star", "space": "tip"}),
    ("ompl_rrt_connect_joint", "ompl", {"planner": "rrt_connect", "space": "joint"}),
    ("bezier_pso", "bezier_opt", {"optimizer": "pso", "degree": 6}),
)


def _faceted_rows() -> list[dict]:
    """Made-up rows of :data:`FACETED` on 12 scenes of known clutter, a few failures."""
    rng = np.random.default_rng(3)
    rows = []
    for s in range(12):
        clutter = 0.02 * s
        for name, kind, options in FACETED:
            for seed in range(3):
                ok = bool(rng.random() < 0.8) or name == "shortest"
                rows.append(
                    {
                        "run_id": f"s{s}/{name}/{seed}", "scenario": f"s{s:05d}",
                        "family": "open", "planner": name, "planner_kind": kind,
                        "planner_options": json.dumps({"kind": kind, **options}),
                        "seed": seed, "clutter": clutter, "path_exists": s != 5,
                        "success": ok and s != 5,
                        "failure_reason": "" if ok else "timeout",
                        "gap_pct": 0.0 if name == "shortest" else float(rng.uniform(0, 9)),
                        "planning_time_s": float(rng.uniform(1e-3, 1.0)),
                    }
                )  # fmt: skip
    return rows


def _panels_hold_their_families(fig, rows, *, shared_y: bool = True) -> dict:
    """Assert one panel per family present, titled by it, with exactly its planners' lines
    in their colours; returns planner -> its line (the first artist labelled by it)."""
    from matplotlib.colors import to_hex

    from harness.bench.colours import by_family
    from harness.sweep.facets import row_colours, row_planners
    from planners import family_label

    groups = by_family(row_planners(rows))
    assert list(groups) == ["tip_grid", "sampling_tip", "sampling_joint", "metaheuristic"]
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title() for ax in panels] == [family_label(f) for f in groups]
    colours = row_colours(rows)
    found = {}
    for ax, members in zip(panels, groups.values(), strict=True):
        labels, handles = ax.get_legend_handles_labels()[::-1]
        assert labels == [p.name for p in members]
        for name, handle in zip(labels, handles, strict=True):
            line = handle.lines[0] if hasattr(handle, "lines") else handle
            assert to_hex(line.get_color()) == colours[name]
            found[name] = line
    assert all(panels[0].get_shared_x_axes().joined(panels[0], ax) for ax in panels)
    joined = [panels[0].get_shared_y_axes().joined(panels[0], ax) for ax in panels[1:]]
    assert joined == [shared_y] * len(joined)
    return found


def test_success_and_the_performance_profile_are_a_panel_per_planner_family() -> None:
    from harness.sweep.report import performance_profile_figure, success_vs_clutter_figure

    rows = _faceted_rows()
    lines = _panels_hold_their_families(success_vs_clutter_figure(rows, bins=1), rows)
    for name, line in lines.items():
        mine = [r for r in rows if r["planner"] == name and r["path_exists"]]
        want = 100 * sum(r["success"] for r in mine) / len(mine)
        np.testing.assert_allclose(np.asarray(line.get_ydata(), float), [want])
    lines = _panels_hold_their_families(performance_profile_figure(rows), rows)
    for name, line in lines.items():
        mine = [r for r in rows if r["planner"] == name and r["path_exists"]]
        assert np.asarray(line.get_ydata(), float)[-1] == pytest.approx(
            100 * sum(r["success"] for r in mine) / len(mine)
        )


def test_the_gap_against_clutter_is_the_median_and_quartiles_of_each_bin() -> None:
    from harness.sweep.report import gap_by_clutter, gap_vs_clutter_figure

    rows = _faceted_rows()
    bins = 3
    # Brute force: the clutter of the rows with a path, cut at its terciles.
    clutters = sorted(r["clutter"] for r in rows if r["path_exists"])
    edges = [_percentile(clutters, 100 * k / bins) for k in range(bins + 1)]
    got = gap_by_clutter(rows, bins)
    # Each family's own y axis: their gaps differ by orders of magnitude.
    lines = _panels_hold_their_families(gap_vs_clutter_figure(rows, bins), rows, shared_y=False)
    for name, *_ in FACETED:
        want = []
        for k in range(bins):
            gaps = [
                r["gap_pct"] for r in rows
                if r["planner"] == name and r["success"]
                and edges[k] <= r["clutter"] and (r["clutter"] < edges[k + 1] or k == bins - 1)
            ]  # fmt: skip
            if gaps:
                mid = 100 * (edges[k] + edges[k + 1]) / 2
                want.append((mid, statistics.median(gaps), _percentile(gaps, 25),
                             _percentile(gaps, 75), len(gaps)))  # fmt: skip
        assert len(want) == bins
        bins_got = [
            (100 * (g.clutter_low + g.clutter_high) / 2, g.median_pct, g.q25_pct, g.q75_pct, g.runs)
            for g in got[name]
        ]
        np.testing.assert_allclose(bins_got, want)
        xy = lines[name].get_xydata()
        np.testing.assert_allclose(xy, [(m, med) for m, med, *_ in want])
    assert all(g.median_pct == 0.0 for g in got["shortest"])


def test_a_sweep_of_the_default_suite_colours_its_planners_as_the_planner_table_does() -> None:
    from harness.bench.colours import PlannerIdentity, planner_colours
    from harness.core.scenario_file import load_scenario
    from harness.sweep.facets import row_colours
    from tests.conftest import ROOT

    suite = load_suite(ROOT / "suites" / "default.toml")
    # The rows a sweep stores: kind and the table as JSON (runs.py), one per planner.
    rows = [
        {"planner": n, "planner_kind": t["kind"], "planner_options": json.dumps(dict(t))}
        for n, t in suite.planners.items()
    ]
    sweep = row_colours(rows)
    assert len(set(sweep.values())) == len(sweep) == 12
    case1 = load_scenario(ROOT / "scenarios" / "case1.toml")
    bench = planner_colours(PlannerIdentity(n, s.kind, s.table) for n, s in case1.planners.items())
    assert {n: sweep[n] for n in sweep if n in bench} == {n: bench[n] for n in sweep if n in bench}
    assert len(set(sweep) & set(bench)) == 11

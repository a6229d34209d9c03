"""The findings in words: their numbers against scipy and plain loops, their verdicts on rows
whose answer is known, and the README section they rewrite."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.sweep.findings import (
    BEGIN_MARKER,
    END_MARKER,
    blocked_problems,
    findings_markdown,
    replace_section,
    standings,
)
from harness.sweep.generator import generate_scenario
from harness.sweep.report import write_report
from harness.sweep.storage import SWEEP_FORMAT, write_part
from harness.sweep.suite import load_suite
from tests.harness.sweep.suites import LINE, write_suite

# Scenes of one generated family; which are open is the rows' say (the line's runs).
SCENES = [f"open_{i:05d}" for i in range(13)]
OPEN, BLOCKED = SCENES[:3], SCENES[3:]


def _row(scene: str, planner: str, kind: str, seed: int, ok: bool, gap: float, t: float) -> dict:
    return {
        "run_id": f"{scene}/{planner}/{seed}",
        "suite": "known",
        "scenario": scene,
        "planner": planner,
        "planner_kind": kind,
        "seed": seed,
        "family": "open",
        "clutter": 0.1,
        "path_exists": True,
        "reference_length_cm": 50.0,
        "success": ok,
        "failure_reason": "" if ok else "path_rejected",
        "gap_pct": gap if ok else math.nan,
        "planning_time_s": t,
    }


def _known_rows() -> list[dict]:
    """The line is certified on the open scenes only; ``exact`` is the shortest everywhere;
    ``sampler`` (two seeds) is 3 to 6% longer on the blocked scenes; ``curve`` is 1% longer
    and fails one blocked scene."""
    rows = []
    for i, scene in enumerate(OPEN + BLOCKED):
        blocked = scene in BLOCKED
        rows.append(_row(scene, "line", "line", 0, not blocked, 0.0, 1e-4))
        rows.append(_row(scene, "exact", "shortest", 0, True, 0.0, 0.010))
        for seed in range(2):
            gap = 3.0 + 0.3 * i + seed if blocked else 0.0
            rows.append(_row(scene, "sampler", "ompl", seed, True, gap, 0.004 + 0.001 * seed))
        failed = scene == BLOCKED[-1]
        gap = 1.0 + 0.01 * i if blocked else 0.0
        rows.append(_row(scene, "curve", "bezier_opt", 0, not failed, gap, 0.050))
    return rows


def test_a_problem_is_open_where_the_straight_line_is_certified() -> None:
    open_, blocked = blocked_problems(_known_rows())
    assert open_ == set(OPEN) and blocked == set(BLOCKED)
    without_line = [r for r in _known_rows() if r["planner"] != "line"]
    assert blocked_problems(without_line) == (set(), set(OPEN + BLOCKED))


def test_the_standings_equal_scipys_intervals_and_plain_medians() -> None:
    from scipy.stats import binomtest

    rows = _known_rows()
    for s in standings(rows, set(BLOCKED)):
        mine = [r for r in rows if r["planner"] == s.planner and r["scenario"] in BLOCKED]
        wins = [r for r in mine if r["success"]]
        assert (s.runs, s.successes) == (len(mine), len(wins))
        ci = binomtest(len(wins), len(mine)).proportion_ci(method="wilson")
        assert (s.ci_low, s.ci_high) == pytest.approx((ci.low, ci.high), abs=1e-9)
        gaps = sorted(r["gap_pct"] for r in wins)
        assert s.median_gap_pct == pytest.approx(
            float(np.median(gaps)) if gaps else math.nan, nan_ok=True
        )
        assert s.gap_ci_low <= s.median_gap_pct <= s.gap_ci_high or not gaps
        times = sorted(r["planning_time_s"] for r in mine)
        assert s.median_time_s == pytest.approx(float(np.median(times)))


def test_the_findings_name_the_winners_the_rows_were_built_with() -> None:
    text = findings_markdown(_known_rows(), figures=[("gap against clutter", "g.png")])
    assert "On 3 of 13 scenes with a path the paper's straight line is collision-free" in text
    assert "**Blocked scenes (10)" in text
    table = [ln for ln in text.splitlines() if ln.startswith("  | `")]
    # Most successful first, then the shorter median gap: the line last, certified nowhere.
    assert [re.match(r"  \| `(\w+)`", ln)[1] for ln in table] == [
        "exact",
        "sampler",
        "curve",
        "line",
    ]
    assert "| `curve` | 9/10 (" in text and "| `line` | 0/10 (0% to " in text
    assert "**Reliable:** `exact` and `sampler`" in text
    assert "The fastest of them is `sampler` (median 4.5 ms)" in text
    assert "no planner is significantly shorter than `exact`" in text
    assert (
        "the best optimised curve, `curve`" in text and "best sampling planner, `sampler`" in text
    )
    assert "`curve` is significantly shorter" in text
    assert "[gap against clutter](g.png)" in text


def test_too_few_blocked_scenes_for_a_significant_difference_are_said_to_be_too_few() -> None:
    # Three blocked scenes: no Wilcoxon test of three differences reaches p < 0.05.
    rows = [r for r in _known_rows() if r["scenario"] in OPEN + BLOCKED[:3]]
    text = findings_markdown(rows)
    assert "no pair of planners differs significantly in gap on the 3 blocked scenes" in text
    assert "no planner is significantly shorter than" not in text


def test_a_sweep_without_blocked_scenes_says_the_planners_are_not_told_apart() -> None:
    rows = [r for r in _known_rows() if r["scenario"] in OPEN]
    text = findings_markdown(rows)
    assert "Every scene with a path is open" in text
    assert "Blocked scenes" not in text


def _readme(path: Path, inside: str = "old text\n") -> Path:
    path.write_text(f"# Title\n\nintro\n{BEGIN_MARKER}\n{inside}{END_MARKER}\n\nafter\n")
    return path


def test_the_section_replaces_only_what_lies_between_the_markers(tmp_path) -> None:
    readme = _readme(tmp_path / "README.md")
    once = replace_section(readme, "## New\n\nbody\n")
    assert once == f"# Title\n\nintro\n{BEGIN_MARKER}\n## New\n\nbody\n{END_MARKER}\n\nafter\n"
    readme.write_text(once)
    assert replace_section(readme, "## New\n\nbody\n") == once


@pytest.mark.parametrize("text", ["no markers\n", f"{END_MARKER}\n{BEGIN_MARKER}\n"])
def test_a_readme_without_its_markers_is_refused_before_anything_is_written(
    tmp_path, text, capsys
) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(text)
    out = tmp_path / "report"
    code = main(["report", str(tmp_path / "nowhere"), "--out", str(out), "--readme", str(readme)])
    err = capsys.readouterr().err
    assert code != 0 and str(readme) in err and "Traceback" not in err
    assert not out.exists() and readme.read_text() == text


def _sweep_folder(tmp_path: Path, rows: list[dict]) -> Path:
    suite = load_suite(write_suite(tmp_path / "known.toml", "known", 3, {"open": 13}, LINE))
    sweep = tmp_path / "sweep"
    (sweep / "scenarios").mkdir(parents=True)
    for i in range(len(SCENES)):
        g = generate_scenario(suite, "open", i, reference=False)
        (sweep / "scenarios" / f"{g.name}.toml").write_text(g.toml, encoding="utf-8")
    (sweep / "sweep.json").write_text(f'{{"suite": "known", "format": {SWEEP_FORMAT}}}')
    write_part(sweep / "runs", "part-0.parquet", rows)
    return sweep


def test_the_report_rewrites_the_readme_with_links_that_resolve(tmp_path) -> None:
    sweep = _sweep_folder(tmp_path, _known_rows())
    (tmp_path / "docs").mkdir()
    readme = _readme(tmp_path / "docs" / "README.md")
    out = tmp_path / "out" / "report"
    write_report(sweep, out, readme=readme)
    text = readme.read_text()
    assert text.startswith("# Title\n\nintro\n") and text.endswith(f"{END_MARKER}\n\nafter\n")
    assert "old text" not in text and "\n### Which planner wins where\n" in text
    links = re.findall(r"\]\(([^)]+\.png)\)", text)
    assert links and all((readme.parent / link).resolve().is_file() for link in links)
    assert all(link.startswith("../out/report/") for link in links)
    assert (out / "findings.md").read_text().startswith("# Which planner wins where: sweep known")

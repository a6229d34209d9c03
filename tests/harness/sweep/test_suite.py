"""The suite file: refused naming the file, the field and the value; checked whole when it is
read (the limits of a scenario file, and every planner table built), so that a bad option
names the suite file and nothing is started or written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from harness.cli import main
from harness.core.scenario_file import MAX_NESTING
from harness.sweep.generator import FAMILIES
from harness.sweep.suite import SuiteError, load_suite
from tests.conftest import ROOT
from tests.harness.sweep.suites import LINE, suite_text, write_suite


def _suite(tmp_path: Path, planners: str) -> Path:
    return write_suite(tmp_path / "checked.toml", "checked", 3, {"open": 3}, planners)


def test_a_typo_in_a_planner_option_names_the_suite_and_writes_nothing(tmp_path: Path) -> None:
    suite = _suite(tmp_path, '[planners.shortest]\nkind = "shortest"\nresolution_cmm = 0.5\n')
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "harness", "sweep", str(suite), "--out", str(out), "--quiet"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode != 0
    assert f"{suite}: planners.shortest.resolution_cmm: unknown key" in done.stderr
    assert not out.exists()


def test_a_typo_given_an_empty_out_folder_leaves_it_empty(tmp_path: Path) -> None:
    from harness.sweep.engine import run_sweep

    suite = _suite(tmp_path, '[planners.a]\nkind = "astar"\nresolution_cmm = 0.5\n')
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(SuiteError) as err:
        run_sweep(suite, out, workers=1, stream=None)
    assert (err.value.file, err.value.field) == (str(suite), "planners.a.resolution_cmm")
    assert list(out.iterdir()) == []


@pytest.mark.parametrize(
    ("table", "field", "shown"),
    [
        ('kind = "astar"\nbudget_s = 1e12', "planners.p.budget_s", "(got 1000000000000.0)"),
        ('kind = "astar"\nresolution_cm = 1e-6', "planners.p.resolution_cm", "(got 1e-06)"),
        ('kind = "line"\nseeds = 1_000_000_000', "planners.p.seeds", "(got 1000000000)"),
        ('kind = "astar"\nbudget_checks = 0', "planners.p.budget_checks", "(got 0)"),
    ],
)
def test_a_planner_option_out_of_bounds_names_the_suite(
    tmp_path: Path, table: str, field: str, shown: str
) -> None:
    suite = _suite(tmp_path, f"[planners.p]\n{table}\n")
    with pytest.raises(SuiteError) as err:
        load_suite(suite)
    assert err.value.field == field
    assert str(err.value).startswith(f"{suite}: {field}: ") and shown in str(err.value)


def test_a_suite_nested_too_deeply_is_refused_before_parsing(tmp_path: Path) -> None:
    deep = "[" * (MAX_NESTING + 1) + "]" * (MAX_NESTING + 1)
    suite = _suite(tmp_path, f'[planners.line]\nkind = "line"\nextra = {deep}\n')
    with pytest.raises(
        SuiteError, match=rf"{suite}: nests arrays or tables {MAX_NESTING + 1} deep"
    ):
        load_suite(suite)
    very_deep = "[" * 5000 + "]" * 5000  # the parser alone would exceed the recursion limit
    with pytest.raises(SuiteError, match=r"checked.toml: nests arrays or tables 5000 deep"):
        load_suite(_suite(tmp_path, f'[planners.line]\nkind = "line"\nextra = {very_deep}\n'))


def test_a_suite_larger_than_a_scenario_file_may_be_is_refused(tmp_path: Path) -> None:
    from harness.core.scenario_file import MAX_FILE_BYTES

    suite = _suite(tmp_path, '[planners.line]\nkind = "line"\n' + "#" * MAX_FILE_BYTES + "\n")
    with pytest.raises(SuiteError, match=r"checked.toml: is larger than 1,048,576 bytes"):
        load_suite(suite)


def test_the_shipped_suites_pass_the_whole_check() -> None:
    for name in ("default", "large", "reference"):
        suite = load_suite(ROOT / "suites" / f"{name}.toml")
        assert suite.planners["astar"]["budget_checks"] == 1_000_000


def test_the_default_suite_holds_every_family_of_scenes_and_of_planners() -> None:
    default = load_suite(ROOT / "suites" / "default.toml")
    reference = load_suite(ROOT / "suites" / "reference.toml")
    assert {f for f, _ in default.counts} == {f for f, _ in reference.counts} == set(FAMILIES)
    assert reference.total >= 1000 and default.total >= 5 * len(FAMILIES)
    tables = list(default.planners.values())
    kinds = {t["kind"] for t in tables}
    assert {"line", "shortest", "astar", "theta_star", "astar_joint", "ompl"} <= kinds
    assert {"bezier_opt", "nurbs_opt"} <= kinds
    ompl = [t for t in tables if t["kind"] == "ompl"]
    assert {("rrt_connect", "tip"), ("rrt_star", "tip"), ("bit_star", "tip")} <= {
        (t["planner"], t["space"]) for t in ompl
    }
    assert any(t["space"] == "joint" for t in ompl)
    curves = [t for t in tables if t["kind"] in ("bezier_opt", "nurbs_opt")]
    assert {t.get("optimizer", "slsqp") for t in curves} - {"slsqp"}  # a metaheuristic too
    # Randomised planners run 3 seeds; every search stops on a work budget.
    for t in ompl + [t for t in curves if t.get("optimizer", "slsqp") != "slsqp"]:
        assert t["seeds"] >= 3
    for t in ompl + [t for t in tables if t["kind"] in ("shortest", "astar", "theta_star")]:
        assert t["budget_checks"] > 0


@pytest.mark.parametrize(
    ("edit", "field", "shown"),
    [
        (("[families.sparse]", "[families.nebula]"), "families.nebula", "known families: open"),
        (("count = 3", "count = 0"), "families.sparse.count", "(got 0)"),
        (("count = 3", "count = -4"), "families.sparse.count", "(got -4)"),
        (("seed = 5", 'seed = "five"'), "seed", "(got 'five')"),
        (("seed = 5", "seed = 1.5"), "seed", "(got 1.5)"),
        (("seed = 5", "seed = -1"), "seed", "(got -1)"),
        (("seed = 5", "seed = true"), "seed", "(got True)"),
        (('kind = "line"', 'kind = "warp"'), "planners.line.kind", "known kinds:"),
    ],
    ids=[
        "unknown-family",
        "count-zero",
        "count-negative",
        "seed-text",
        "seed-float",
        "seed-negative",
        "seed-bool",
        "planner-kind",
    ],
)
def test_bad_suite_files_are_refused_naming_file_field_and_value(
    edit, field, shown, tmp_path, capsys
) -> None:
    text = suite_text("fam", 5, {"sparse": 3}, LINE).replace(*edit)
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SuiteError) as err:
        load_suite(path)
    assert str(path) in str(err.value) and field in str(err.value) and shown in str(err.value)
    out = tmp_path / "out"
    code = main(["sweep", str(path), "--out", str(out), "--quiet"])
    captured = capsys.readouterr().err
    assert code != 0 and "Traceback" not in captured and field in captured
    assert not out.exists()


def test_the_large_suite_runs_every_planner_the_scenario_files_name_with_ten_seeds() -> None:
    """Every planner of the shipped scenario files, with the same options, but the paper's
    curves (their control points are a paper case's, so no generated scene's start and goal
    lie on them); at least 10 seeds for a randomised planner."""
    import tomllib

    large = load_suite(ROOT / "suites" / "large.toml")
    assert {f for f, _ in large.counts} == set(FAMILIES)
    named: dict[str, dict] = {}
    for case in sorted((ROOT / "scenarios").glob("case*.toml")):
        for name, table in tomllib.loads(case.read_text())["planners"].items():
            if table["kind"] not in ("bezier", "nurbs"):
                named.setdefault(name, table)
    assert set(large.planners) == set(named) | {"line"}
    # The suite's own budgets, and the metaheuristics' evaluations (its header says why).
    budgets = (
        "seeds",
        "budget_s",
        "budget_checks",
        "budget_iterations",
        "evaluations",
        "population",
    )
    for name, table in named.items():
        mine = large.planners[name]
        assert {k: v for k, v in mine.items() if k not in budgets} == {
            k: v for k, v in table.items() if k not in budgets
        }, name
        if "seeds" in table:
            assert mine["seeds"] >= 10, name

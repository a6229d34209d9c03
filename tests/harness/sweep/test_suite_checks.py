"""A suite is checked whole when it is read: the limits of a scenario file, and every planner
table built, so that a bad option names the suite file and nothing is started or written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from harness.core.scenario_file import MAX_NESTING
from harness.sweep.suite import SuiteError, load_suite
from tests.conftest import ROOT

HEAD = """format = 1
name = "checked"
seed = 3
[families.open]
count = 3
"""


def _suite(tmp_path: Path, planners: str, head: str = HEAD) -> Path:
    path = tmp_path / "checked.toml"
    path.write_text(head + planners, encoding="utf-8")
    return path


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
    for name in ("default", "large"):
        suite = load_suite(ROOT / "suites" / f"{name}.toml")
        assert suite.planners["astar"]["budget_checks"] == 1_000_000

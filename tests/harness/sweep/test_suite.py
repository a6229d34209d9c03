"""The scenario generator: deterministic files, draws within each family's bounds, a real
reference, and suite files refused with the file, the field and the value."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points
from harness.sweep.suite import (
    FAMILIES,
    MIN_START_GOAL_CM,
    SuiteError,
    generate_scenario,
    load_suite,
)
from tests.conftest import ROOT

SUITE = """format = 1
name = "fam"
seed = {seed}
[families.sparse]
count = 3
[planners.line]
kind = "line"
"""


def _suite(tmp_path: Path, seed: object = 5, text: str = SUITE) -> Path:
    path = tmp_path / "suite.toml"
    path.write_text(text.format(seed=seed), encoding="utf-8")
    return path


def test_the_same_seed_gives_the_same_files_and_another_seed_other_files(tmp_path) -> None:
    suite = load_suite(_suite(tmp_path))
    first = [
        generate_scenario(suite, fam, i, reference=False).toml for fam in FAMILIES for i in range(2)
    ]
    again = [
        generate_scenario(suite, fam, i, reference=False).toml for fam in FAMILIES for i in range(2)
    ]
    assert first == again
    (tmp_path / "other").mkdir()
    other = load_suite(_suite(tmp_path / "other", seed=6))
    assert generate_scenario(other, "sparse", 0, reference=False).toml != first[2]


def test_generated_files_are_ordinary_scenarios_within_their_family(tmp_path) -> None:
    suite = load_suite(_suite(tmp_path))
    for fam in FAMILIES.values():
        for i in range(3):
            g = generate_scenario(suite, fam.name, i, reference=False)
            path = tmp_path / f"{g.name}.toml"
            path.write_text(g.toml, encoding="utf-8")
            sc = load_scenario(path)  # checks every field, and start and goal acceptable
            assert sc.name == g.name and sc.generated["family"] == fam.name
            assert fam.obstacles[0] <= len(sc.obstacles) <= fam.obstacles[1]
            assert {o.shape for o in sc.obstacles} <= set(fam.shapes)
            assert sc.generated["shapes"] == ",".join(sorted({o.shape for o in sc.obstacles}))
            lo, hi = fam.link_radius_cm
            assert lo <= sc.arm.link_radius <= hi
            assert sc.arm.elbow.value in fam.elbows
            assert math.dist(sc.start, sc.goal) >= MIN_START_GOAL_CM
            assert list(sc.planners) == ["line"]


def test_the_recorded_reference_is_the_straight_line_where_nothing_is_in_the_way(tmp_path) -> None:
    suite = load_suite(_suite(tmp_path))
    checked = 0
    for i in range(12):
        g = generate_scenario(suite, "open", i)
        path = tmp_path / f"{g.name}.toml"
        path.write_text(g.toml, encoding="utf-8")
        sc = load_scenario(path)
        u = np.linspace(0.0, 1.0, 4001)[:, None]
        line = np.asarray(sc.start) + u * (np.asarray(sc.goal) - np.asarray(sc.start))
        if np.all(classify_points(sc, line).classes == PointClass.ACCEPTABLE):
            assert sc.generated["path_exists"] is True
            assert sc.generated["reference_length_cm"] == pytest.approx(
                math.dist(sc.start, sc.goal), abs=1e-6
            )
            checked += 1
        elif sc.generated["path_exists"]:
            assert sc.generated["reference_length_cm"] > math.dist(sc.start, sc.goal)
    assert checked >= 2


def test_the_shipped_suites_hold_a_few_hundred_and_over_a_thousand_scenarios() -> None:
    default = load_suite(ROOT / "suites" / "default.toml")
    large = load_suite(ROOT / "suites" / "large.toml")
    assert 200 <= default.total < 1000 <= large.total
    assert {f for f, _ in large.counts} == set(FAMILIES)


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
    text = SUITE.format(seed=5).replace(*edit)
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

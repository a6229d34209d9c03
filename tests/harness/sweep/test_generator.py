"""The scenario generator: deterministic files, draws within each family's bounds, a real
reference."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points
from harness.sweep.generator import FAMILIES, MIN_START_GOAL_CM, generate_scenario
from harness.sweep.suite import load_suite
from tests.harness.sweep.suites import LINE, write_suite


def _suite(tmp_path: Path, seed: int = 5) -> Path:
    return write_suite(tmp_path / "suite.toml", "fam", seed, {"sparse": 3}, LINE)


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

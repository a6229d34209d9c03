"""Every planner option has bounds from what it means; a value past one, or a value of no
meaning, is refused when the table is read, naming the file, the field and the value."""

from __future__ import annotations

from pathlib import Path

import pytest

from harness.core.errors import ScenarioError
from harness.core.scenario_file import load_scenario
from planners import build_planner
from tests.conftest import SCENARIOS

# (planner table without its header, the field, the value written, a word of the message)
CASES = [
    ('kind = "shortest"', "resolution_cm", 1e-6, "nodes"),
    ('kind = "theta_star"', "resolution_cm", 1e-6, "nodes"),
    ('kind = "astar"', "resolution_cm", 0.04, "nodes"),  # 2501 x 1251 nodes over 100 x 50 cm
    ('kind = "astar"', "resolution_cm", 20.0, "at most"),
    ('kind = "astar_joint"', "resolution_rad", 1e-6, "nodes"),
    ('kind = "astar_joint"', "resolution_rad", 2.0, "at most"),
    ('kind = "astar"', "sample_step_cm", 1e-6, "at least"),
    ('kind = "theta_star"', "safety_cm", 50.0, "at most"),
    ('kind = "astar_joint"', "sample_step_rad", 1e-9, "at least"),
    ('kind = "bezier_opt"', "samples", 1_000_000_000_000, "at most"),
    ('kind = "nurbs_opt"', "samples", 100_001, "at most"),
    ('kind = "line"', "samples", 100_001, "at most"),
    ('kind = "line"', "budget_s", 1e12, "at most"),
    ('kind = "ompl"\nplanner = "rrt_connect"', "seeds", 1_000_000_000, "at most"),
    ('kind = "astar"', "seeds", 10_001, "at most"),
    ('kind = "astar"', "budget_checks", 10**10, "at most"),
    ('kind = "astar"', "budget_checks", 0, "at least"),
    ('kind = "theta_star"', "budget_iterations", 10**9, "at most"),
    ('kind = "ompl"\nplanner = "rrt_star"', "budget_checks", 2 * 10**9, "at most"),
    ('kind = "ompl"\nplanner = "rrt_connect"', "resolution_cm", 1e-6, "at least"),
    ('kind = "ompl"\nplanner = "rrt_connect"', "safety_cm", 100.0, "at most"),
    ('kind = "bezier_opt"', "epochs", 10**7, "at most"),
    ('kind = "bezier_opt"', "evaluations", 10**9, "at most"),
    ('kind = "bezier_opt"', "population", 10**6, "at most"),
    ('kind = "bezier_opt"', "constraint_samples", 10**6, "at most"),
    ('kind = "bezier_opt"', "search_radius_cm", 1e6, "at most"),
    ('kind = "bezier_opt"', "margin_cm", 1e3, "at most"),
    ('kind = "bezier_opt"', "degree", 1000, "at most"),
    ('kind = "bezier_opt"', "budget_iterations", 10**9, "at most"),
    ('kind = "nurbs_opt"', "order", 100, "at most"),
    ('kind = "nurbs_opt"', "control_points", 10**4, "at most"),
]


def _scenario_with(tmp_path: Path, table: str) -> Path:
    text = (SCENARIOS / "case1.toml").read_text(encoding="utf-8").split("[planners.")[0]
    path = tmp_path / "bounds.toml"
    path.write_text(f"{text}[planners.p]\n{table}\n", encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("table", "key", "value", "word"),
    CASES,
    ids=[f"{t.split()[2][1:-1]}-{k}" for t, k, _, _ in CASES],
)
def test_an_option_past_its_bound_names_the_file_the_field_and_the_value(
    tmp_path: Path, table: str, key: str, value: float, word: str
) -> None:
    path = _scenario_with(tmp_path, f"{table}\n{key} = {value!r}")
    scenario = load_scenario(path)
    with pytest.raises(ScenarioError) as err:
        build_planner(scenario, "p")
    message = str(err.value)
    assert err.value.field == f"planners.p.{key}"
    assert message.startswith(f"{path}: planners.p.{key}: ")
    assert f"(got {value!r})" in message and word in message


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ('kind = "shortest"', "resolution_cm", 0.07),  # 1429 x 715 = 1,021,735 nodes
        ('kind = "astar_joint"', "resolution_rad", 0.003),
        ('kind = "line"', "samples", 100_000),
        ('kind = "line"', "budget_s", 3600.0),
        ('kind = "astar"', "seeds", 10_000),
        ('kind = "astar"', "budget_checks", 1_000_000_000),
    ],
)
def test_a_value_at_or_inside_its_bound_is_accepted(
    tmp_path: Path, table: str, key: str, value: float
) -> None:
    scenario = load_scenario(_scenario_with(tmp_path, f"{table}\n{key} = {value!r}"))
    build_planner(scenario, "p")


# (planner table without its header, ending in the bad line; the field; a word of the message)
REFUSED = [
    ('kind = "shortest"\nconnectivity = 12', "connectivity", "must be 8 or 16"),
    ('kind = "shortest"\nresolution_cm = 0.0', "resolution_cm", "must be positive"),
    ('kind = "shortest"\nsafety_cm = -0.1', "safety_cm", ">= 0"),
    ('kind = "shortest"\nbudget_s = -1.0', "budget_s", "must be positive"),
    ('kind = "shortest"\noptimiser = "pso"', "optimiser", "unknown key"),
    ('kind = "theta_star"\nconnectivity = 8', "connectivity", "unknown key"),
    ('kind = "bezier_opt"\noptimizer = "annealing"', "optimizer", "must be one of slsqp, pso"),
    ('kind = "bezier_opt"\nbudget_s = 0.0', "budget_s", "positive"),
    ('kind = "bezier_opt"\nepochs = 0', "epochs", "at least 1"),
    ('kind = "bezier_opt"\nevaluations = 0', "evaluations", "at least 1"),
    ('kind = "bezier_opt"\npopulation = 4', "population", "at least 5"),
    ('kind = "bezier_opt"\nmargin_cm = 0.0', "margin_cm", "positive"),
    ('kind = "bezier_opt"\ndegree = 1', "degree", "at least 2"),
    ('kind = "ompl"\nplanner = "rrt_sharp"', "planner", "(got 'rrt_sharp')"),
    ('kind = "ompl"\nplanner = "bit_star"\nspace = "cartesian"', "space", "'cartesian'"),
    ('kind = "ompl"\nplanner = "bit_star"\nresolution_cm = 0.0', "resolution_cm", "0.0"),
    ('kind = "ompl"\nplanner = "bit_star"\nsimplify = "yes"', "simplify", "'yes'"),
    ('kind = "ompl"\nplanner = "bit_star"\nsafety_cm = -0.5', "safety_cm", "-0.5"),
    ('kind = "ompl"\nplanner = "bit_star"\nbudget_s = -1.0', "budget_s", "-1.0"),
    ('kind = "ompl"\nplanner = "bit_star"\nrange = 3.0', "range", "unknown key"),
    ('kind = "ompl"\nspace = "tip"', "planner", "missing"),
]


@pytest.mark.parametrize(
    ("table", "key", "word"),
    REFUSED,
    ids=[f"{t.split()[2][1:-1]}-{k}" for t, k, _ in REFUSED],
)
def test_a_value_of_no_meaning_names_the_file_the_field_and_why(
    tmp_path: Path, table: str, key: str, word: str
) -> None:
    path = _scenario_with(tmp_path, table)
    with pytest.raises(ScenarioError) as err:
        build_planner(load_scenario(path), "p")
    assert err.value.field == f"planners.p.{key}"
    assert str(err.value).startswith(f"{path}: planners.p.{key}: ") and word in str(err.value)

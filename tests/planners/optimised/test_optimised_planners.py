"""bezier_opt and nurbs_opt end to end: built from scenario tables, densely re-checked."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from harness.core.certificate import certify_joint_path
from harness.core.errors import ScenarioError
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points
from planners import NoPath, build_planner, check_path, planner_class
from planners.optimised._planner import OptimisedCurvePlanner, shortest_reference

DENSE = 200_001
LENGTH_TOLERANCE_CM = 0.01  # the reference keeps 0.01 cm more clearance than the curves
TABLES = {
    "bezier_opt": 'kind = "bezier_opt"\ndegree = 6',
    "nurbs_opt": 'kind = "nurbs_opt"\norder = 4\ncontrol_points = 8',
}


def _with_planner(
    edited_case: Callable[..., Path],
    table: str,
    *extra: tuple[str, str],
    case: str = "case2",
    name: str = "edited.toml",
) -> Scenario:
    path = edited_case(("[paper]\n", f"[planners.opt]\n{table}\n\n[paper]\n"), *extra, name=name)
    if case == "case1":
        text = path.read_text(encoding="utf-8")
        for old, new in (
            ("center = [34.0, 17.0]", "center = [37.0, 15.0]"),
            ("center = [18.0, 31.0]", "center = [35.0, 36.0]"),
            ("center = [8.0, 42.0]", "center = [15.0, 36.0]"),
            ("center = [-12.0, 36.0]", "center = [-11.0, 39.0]"),
        ):
            text = text.replace(old, new, 1)
        path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def _planner(scenario: Scenario, reference: np.ndarray) -> OptimisedCurvePlanner:
    planner = build_planner(scenario, "opt")
    assert isinstance(planner, OptimisedCurvePlanner)
    planner.reference = lambda _scenario: reference
    return planner


@pytest.fixture(scope="module")
def shortest_xy(case1: Scenario, case2: Scenario) -> dict[str, np.ndarray]:
    """The reference (the ``shortest`` planner's path) of each paper case, computed once."""
    return {"case1": shortest_reference(case1), "case2": shortest_reference(case2)}


def _dense(scenario: Scenario, planner: OptimisedCurvePlanner) -> tuple[np.ndarray, float]:
    """Every point of the curve at a 1/200,000 parameter step, checked by the workspace map;
    the joint motion through those poses certified by harness.core.certificate as well."""
    lo, hi = planner.curve.domain
    xy = planner.curve.evaluate(np.linspace(lo, hi, DENSE))
    found = classify_points(scenario, xy)
    if np.all(found.classes == PointClass.ACCEPTABLE):
        motion = certify_joint_path(
            scenario.arm, scenario.obstacles, found.q, margin_cm=scenario.min_clearance_cm
        )
        assert motion.ok, motion.reason
    return found.classes, float(found.min_clearance.min())


def _polyline_length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


@pytest.mark.parametrize("case", ["case1", "case2"])
@pytest.mark.parametrize("kind", TABLES)
def test_slsqp_curve_is_clear_everywhere_and_near_the_shortest(
    edited_case, shortest_xy, kind: str, case: str
) -> None:
    scenario = _with_planner(edited_case, TABLES[kind], case=case)
    planner = _planner(scenario, shortest_xy[case])
    solution = planner.solve(scenario, budget_s=5.0, seed=0)
    classes, dense_min = _dense(scenario, planner)
    assert np.all(classes == PointClass.ACCEPTABLE)
    assert dense_min > 0.0
    assert solution.stats.extra["certified_clearance_cm"] <= dense_min
    # The returned samples pass the harness's own check and end on the start and goal.
    check = check_path(scenario, "opt", solution.path)
    assert check.min_clearance_cm >= dense_min
    length = planner.curve.arc_length()
    reference = _polyline_length(shortest_xy[case])
    assert reference - LENGTH_TOLERANCE_CM <= length <= 1.01 * reference
    assert solution.stats.deterministic
    assert solution.stats.iterations > 0


def test_an_independent_seed_reaches_the_same_length(
    edited_case, seed_polyline, shortest_xy
) -> None:
    """Seeded from a polyline made by scipy's Dijkstra, not from the reference."""
    scenario = _with_planner(edited_case, TABLES["nurbs_opt"], case="case1")
    planner = _planner(scenario, seed_polyline("case1"))
    planner.solve(scenario, budget_s=5.0, seed=0)
    classes, _ = _dense(scenario, planner)
    assert np.all(classes == PointClass.ACCEPTABLE)
    reference = _polyline_length(shortest_xy["case1"])
    assert reference - LENGTH_TOLERANCE_CM <= planner.curve.arc_length() <= 1.01 * reference


def test_the_default_seed_is_the_shortest_planner(edited_case) -> None:
    scenario = _with_planner(edited_case, TABLES["bezier_opt"])
    planner = build_planner(scenario, "opt")
    solution = planner.solve(scenario, budget_s=30.0, seed=0)
    assert solution.stats.extra["reference_time_s"] > 0.0
    reference = _polyline_length(shortest_reference(scenario))
    assert solution.stats.extra["seed_length_cm"] == pytest.approx(reference, rel=0.01)


@pytest.mark.parametrize("kind", TABLES)
def test_a_clearance_margin_holds_at_every_point(edited_case, kind: str) -> None:
    scenario = _with_planner(
        edited_case,
        TABLES[kind],
        ("min_clearance_cm = 0.0 ", "min_clearance_cm = 0.75 "),
    )
    assert scenario.min_clearance_cm == 0.75
    reference = shortest_reference(scenario)
    planner = _planner(scenario, reference)
    planner.solve(scenario, budget_s=5.0, seed=0)
    classes, dense_min = _dense(scenario, planner)
    assert np.all(classes == PointClass.ACCEPTABLE)
    assert dense_min >= 0.75
    length = planner.curve.arc_length()
    assert _polyline_length(reference) - LENGTH_TOLERANCE_CM <= length
    assert length <= 1.01 * _polyline_length(reference)


def _metaheuristic(edited_case, name: str = "pso", epochs: int = 6) -> Scenario:
    table = f'{TABLES["nurbs_opt"]}\noptimizer = "{name}"\nepochs = {epochs}\npopulation = 10'
    return _with_planner(edited_case, table)


@pytest.mark.parametrize("name", ["pso", "boa"])
def test_a_metaheuristic_repeats_for_a_fixed_seed(edited_case, shortest_xy, name: str) -> None:
    scenario = _metaheuristic(edited_case, name)
    planner = _planner(scenario, shortest_xy["case2"])
    first = planner.solve(scenario, budget_s=30.0, seed=3)
    points = planner.curve.control_points.copy()
    again = planner.solve(scenario, budget_s=30.0, seed=3)
    np.testing.assert_array_equal(planner.curve.control_points, points)
    np.testing.assert_array_equal(first.path.xy, again.path.xy)
    planner.solve(scenario, budget_s=30.0, seed=4)
    assert not np.array_equal(planner.curve.control_points, points)
    assert not first.stats.deterministic
    lengths = [length for _, length in first.stats.history]
    assert lengths and all(b < a for a, b in itertools.pairwise(lengths))
    classes, dense_min = _dense(scenario, planner)
    assert np.all(classes == PointClass.ACCEPTABLE) and dense_min > 0.0
    # No curve beats the shortest tip path; a few epochs keep it within 2 % of it.
    reference = _polyline_length(shortest_xy["case2"])
    length = planner.curve.arc_length()
    assert reference - LENGTH_TOLERANCE_CM <= length <= 1.02 * reference


def test_boa_leaves_numpy_logging_and_the_terminal_as_they_were(
    edited_case, shortest_xy, tmp_path, monkeypatch, capfd
) -> None:
    """opytimizer draws from numpy's global generator, logs INFO to stdout and to
    ./opytimizer.log, and can show tqdm bars: none of it may outlast or show from a run."""
    import logging

    scenario = _metaheuristic(edited_case, "boa")
    planner = _planner(scenario, shortest_xy["case2"])
    monkeypatch.chdir(tmp_path)
    planner.solve(scenario, budget_s=30.0, seed=0)  # the opytimizer loggers exist from here
    loggers = {
        name: logger
        for name, logger in logging.Logger.manager.loggerDict.items()
        if name.startswith("opytimizer") and isinstance(logger, logging.Logger)
    }
    assert loggers
    levels = {name: logger.level for name, logger in loggers.items()}
    np.random.seed(123)
    expected = np.random.RandomState(123)
    expected.random_sample(7)
    np.random.random_sample(7)  # both streams are 7 draws in
    first = planner.solve(scenario, budget_s=30.0, seed=5)
    np.testing.assert_array_equal(np.random.random_sample(5), expected.random_sample(5))
    again = planner.solve(scenario, budget_s=30.0, seed=5)  # from another global state
    np.testing.assert_array_equal(first.path.xy, again.path.xy)
    assert {name: logger.level for name, logger in loggers.items()} == levels
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert list(tmp_path.iterdir()) == [tmp_path / "edited.toml"]


@pytest.mark.parametrize("name", ["pso", "boa"])
def test_every_metaheuristic_stops_on_the_same_evaluations_epochs_and_time(
    edited_case, shortest_xy, name: str
) -> None:
    """The population is evaluated once, then once per epoch; each limit is checked after
    an epoch, so a run ends on the first epoch that reaches it."""
    from planners.optimised._optimise import run_metaheuristic

    scenario = _metaheuristic(edited_case, name)
    planner = _planner(scenario, shortest_xy["case2"])
    model = planner.model(scenario)
    theta0 = model.fit(shortest_xy["case2"])
    problem = planner._problem(scenario, model, theta0, scenario.min_clearance_cm + 0.02, 32)

    def run(epochs: int, evaluations: int, budget_s: float) -> tuple[int, int]:
        out = run_metaheuristic(
            problem,
            theta0,
            name,
            epochs=epochs,
            evaluations=evaluations,
            population=10,
            budget_s=budget_s,
            seed=1,
        )
        assert out.evaluations == 10 * (out.iterations + 1)
        return out.iterations, out.evaluations

    assert run(epochs=100, evaluations=45, budget_s=60.0) == (4, 50)
    assert run(epochs=3, evaluations=1000, budget_s=60.0) == (3, 40)
    assert run(epochs=100, evaluations=1, budget_s=60.0) == (1, 20)  # one epoch at least
    # mealpy runs for at least 0.1 s; the butterfly runner stops after its first epoch.
    epochs, _ = run(epochs=10_000, evaluations=10**6, budget_s=1e-9)
    assert epochs == 1 if name == "boa" else 1 <= epochs < 10_000


def test_slsqp_repeats_exactly(edited_case, shortest_xy) -> None:
    scenario = _with_planner(edited_case, TABLES["bezier_opt"])
    planner = _planner(scenario, shortest_xy["case2"])
    a = planner.solve(scenario, budget_s=5.0, seed=0)
    b = planner.solve(scenario, budget_s=5.0, seed=9)
    np.testing.assert_array_equal(a.path.xy, b.path.xy)


def test_no_certified_curve_is_no_path(edited_case) -> None:
    """Seeded on the straight line through the obstacles with no room to move: no path."""
    table = f'{TABLES["bezier_opt"]}\noptimizer = "gwo"\nepochs = 2\npopulation = 5'
    scenario = _with_planner(edited_case, f"{table}\nsearch_radius_cm = 0.01")
    planner = build_planner(scenario, "opt")
    assert isinstance(planner, OptimisedCurvePlanner)
    planner.reference = lambda s: np.array([s.start, s.goal])
    with pytest.raises(NoPath) as err:
        planner.solve(scenario, budget_s=5.0, seed=0)
    assert err.value.reason == "budget"
    assert planner.curve is None


def test_nurbs_needs_enough_control_points(edited_case) -> None:
    scenario = _with_planner(edited_case, 'kind = "nurbs_opt"\norder = 5\ncontrol_points = 4')
    with pytest.raises(ScenarioError, match=r"planners\.opt\.control_points.*order 5"):
        build_planner(scenario, "opt")


def test_both_kinds_are_registered() -> None:
    assert planner_class("bezier_opt").kind == "bezier_opt"
    assert planner_class("nurbs_opt").kind == "nurbs_opt"


@pytest.mark.parametrize("kind", TABLES)
def test_without_obstacles_the_curve_is_the_straight_line(edited_case, kind: str) -> None:
    """Nothing in the way: the shortest tip path is the segment from the start to the goal."""
    import dataclasses

    scenario = dataclasses.replace(_with_planner(edited_case, TABLES[kind]), obstacles=())
    planner = build_planner(scenario, "opt")
    assert isinstance(planner, OptimisedCurvePlanner)
    # Seeded off the line on purpose: a detour through (30, 30).
    planner.reference = lambda s: np.array([s.start, (30.0, 30.0), s.goal])
    planner.solve(scenario, budget_s=5.0, seed=0)
    straight = float(np.hypot(*np.subtract(scenario.goal, scenario.start)))
    # SLSQP stops once a step gains under 3e-4 cm; the detour seed is 2 cm longer.
    assert straight <= planner.curve.arc_length() <= straight * (1.0 + 1e-3)
    assert planner.certificate is not None and planner.certificate.ok


@pytest.mark.parametrize("name", ["woa", "boa"])
def test_a_metaheuristic_table_builds_a_randomised_planner(edited_case, name: str) -> None:
    table = f'{TABLES["nurbs_opt"]}\noptimizer = "{name}"\nseeds = 20'
    planner = build_planner(_with_planner(edited_case, table), "opt")
    assert not planner.deterministic and planner.seeds == 20
    assert planner.kind == "nurbs_opt" and planner.inputs()["optimizer"] == name
    slsqp = build_planner(_with_planner(edited_case, TABLES["nurbs_opt"], name="b.toml"), "opt")
    assert slsqp.deterministic and slsqp.seeds == 1


def test_no_reference_path_is_no_path_of_this_planner(edited_case, shortest_xy) -> None:
    scenario = _with_planner(edited_case, TABLES["bezier_opt"])
    planner = _planner(scenario, shortest_xy["case2"])
    planner.solve(scenario, budget_s=5.0, seed=0)
    assert planner.curve is not None

    def enclosed(_: Scenario) -> np.ndarray:
        raise NoPath("shortest", "disconnected", "start and goal apart")

    planner.reference = enclosed
    with pytest.raises(NoPath) as err:
        planner.solve(scenario, budget_s=5.0, seed=0)
    assert err.value.planner == "opt" and err.value.reason == "disconnected"
    assert planner.curve is None  # nothing of the earlier run is left to report


def test_a_metaheuristic_planner_loads_its_library_when_built_before_any_budget() -> None:
    """mealpy takes seconds to import: building the planner imports it, so a solve's
    budget does not pay for it (the sweep's PSO runs did, in every forked batch)."""
    import subprocess
    import sys

    from tests.conftest import ROOT, SCENARIOS

    script = (
        "import sys\n"
        "from harness.core.scenario_file import load_scenario\n"
        "from planners import build_planner\n"
        f"scenario = load_scenario({str(SCENARIOS / 'case1.toml')!r})\n"
        "before = 'mealpy' in sys.modules\n"
        "build_planner(scenario, 'bezier_pso')\n"
        "print(before, 'mealpy' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", "True"]

"""Work budgets: a run ends on its counted checks or iterations, with kind "work", the same way
every time; the budget type, the tracker, and the tables that ask for a work budget."""

from __future__ import annotations

import numpy as np
import pytest

from harness.core.errors import ScenarioError
from harness.core.scenario import Scenario
from harness.core.scenario_file import parse_scenario
from planners import (
    MAX_BUDGET_CHECKS,
    Budget,
    BudgetTracker,
    NoPath,
    Planner,
    build_planner,
)
from planners.grid.astar import AStarPlanner
from planners.grid.astar_joint import JointAStarPlanner
from planners.grid.theta_star import ThetaStarPlanner
from planners.optimised.bezier_opt import bezier_planner
from planners.sampling.ompl_planner import OmplPlanner

GENEROUS_S = 60.0  # [s]: a wall clock that no run here comes near, so work ends each run


def _budgeted(planner: Planner, **work: int) -> Planner:
    planner.budget = Budget(GENEROUS_S, **work)
    return planner


def _no_path(planner: Planner, scenario: Scenario, seed: int = 0) -> NoPath:
    with pytest.raises(NoPath) as err:
        planner.solve(scenario, budget_s=GENEROUS_S, seed=seed)
    return err.value


GRID = {
    "astar": lambda: AStarPlanner("astar"),
    "theta_star": lambda: ThetaStarPlanner("theta_star"),
    "astar_joint": lambda: JointAStarPlanner("astar_joint"),
}


@pytest.mark.parametrize("kind", sorted(GRID))
def test_a_grid_planner_stops_exactly_at_its_check_and_iteration_budgets(
    case1: Scenario, kind: str
) -> None:
    free = GRID[kind]().solve(case1, budget_s=GENEROUS_S, seed=0).stats
    # The counts of the unbudgeted run are the least budgets that let it finish.
    exact = _budgeted(GRID[kind](), checks=free.collision_checks, iterations=free.iterations)
    again = exact.solve(case1, budget_s=GENEROUS_S, seed=0).stats
    assert (again.collision_checks, again.iterations) == (free.collision_checks, free.iterations)
    for work in ({"checks": free.collision_checks - 1}, {"iterations": free.iterations - 1}):
        first = _no_path(_budgeted(GRID[kind](), **work), case1)
        second = _no_path(_budgeted(GRID[kind](), **work), case1)
        assert (first.reason, first.budget_kind) == ("budget", "work")
        assert first.detail == second.detail  # the counts it stopped at, not a time
        assert "work budget spent" in str(first) and " s of " not in first.detail


def test_the_wall_clock_still_ends_a_grid_run_and_says_time(case1: Scenario) -> None:
    with pytest.raises(NoPath) as timed:
        _budgeted(AStarPlanner("astar"), checks=10**8).solve(case1, budget_s=1e-9, seed=0)
    assert (timed.value.reason, timed.value.budget_kind) == ("budget", "time")
    assert "time budget spent" in str(timed.value)
    # Over both: work is judged first, so the answer does not depend on the machine.
    with pytest.raises(NoPath) as both:
        _budgeted(AStarPlanner("astar"), checks=1).solve(case1, budget_s=1e-9, seed=0)
    assert both.value.budget_kind == "work"


def test_an_ompl_check_budget_ends_a_run_deterministically(case1: Scenario) -> None:
    small = [_no_path(_budgeted(OmplPlanner("o", planner="rrt_connect"), checks=40), case1, 3)]
    small.append(_no_path(_budgeted(OmplPlanner("o", planner="rrt_connect"), checks=40), case1, 3))
    assert all((e.reason, e.budget_kind) == ("budget", "work") for e in small)
    assert small[0].detail == small[1].detail
    # An anytime planner would refine until the clock stops it; with a check budget two runs
    # of a seed stop on the same check and return the same path.
    runs = [
        _budgeted(OmplPlanner("o", planner="rrt_star"), checks=3000).solve(
            case1, budget_s=GENEROUS_S, seed=4
        )
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0].path.xy, runs[1].path.xy)
    assert runs[0].stats.extra["planning_checks"] == runs[1].stats.extra["planning_checks"]
    assert runs[0].stats.extra["planning_checks"] < 3000 + 1000  # stopped near the budget


@pytest.mark.parametrize("optimizer", ["slsqp", "pso"])
def test_an_optimised_curve_stops_on_its_check_budget(case1: Scenario, optimizer: str) -> None:
    # One evaluation already costs 32 windows x 8 samples = 256 counted checks.
    def make() -> Planner:
        return _budgeted(bezier_planner("b", degree=6, optimizer=optimizer), checks=100)

    first, second = _no_path(make(), case1, 2), _no_path(make(), case1, 2)
    assert (first.reason, first.budget_kind) == ("budget", "work")
    assert first.detail == second.detail and "checks of 100" in first.detail


@pytest.mark.parametrize("optimizer", ["slsqp", "pso"])
def test_an_iteration_budget_caps_the_optimiser_and_repeats(
    case1: Scenario, optimizer: str
) -> None:
    def run() -> tuple[int, np.ndarray]:
        planner = _budgeted(bezier_planner("b", degree=6, optimizer=optimizer), iterations=2)
        try:
            sol = planner.solve(case1, budget_s=GENEROUS_S, seed=1)
        except NoPath as e:
            assert (e.reason, e.budget_kind) == ("budget", "work")
            return -1, np.zeros(0)
        return sol.stats.iterations, sol.path.xy

    (n1, xy1), (n2, xy2) = run(), run()
    assert n1 == n2 <= 2
    np.testing.assert_array_equal(xy1, xy2)


def test_an_optimised_curve_within_its_work_budget_reports_the_counted_checks(
    case1: Scenario,
) -> None:
    free = bezier_planner("b", degree=6, optimizer="slsqp").solve(case1, budget_s=60, seed=0)
    exact = _budgeted(
        bezier_planner("b", degree=6, optimizer="slsqp"),
        checks=free.stats.collision_checks,
        iterations=free.stats.iterations,
    ).solve(case1, budget_s=GENEROUS_S, seed=0)
    np.testing.assert_array_equal(exact.path.xy, free.path.xy)
    err = _no_path(
        _budgeted(
            bezier_planner("b", degree=6, optimizer="slsqp"),
            checks=free.stats.collision_checks - 1,
        ),
        case1,
    )
    assert err.budget_kind == "work"


def test_the_tracker_judges_work_before_time_and_names_the_counts() -> None:
    tracker = BudgetTracker("p", Budget(1e-9, checks=10, iterations=5))
    assert tracker.spent(checks=10, iterations=5) == "time"  # at the limit is within it
    assert tracker.spent(checks=11) == "work"
    assert tracker.spent(iterations=6) == "work"
    assert tracker.checks_left(4) == 6 and tracker.iterations_left(7) == -2
    with pytest.raises(NoPath) as err:
        tracker.check(checks=11, iterations=2)
    assert err.value.budget_kind == "work"
    assert err.value.detail == "11 checks of 10, 2 iterations of 5"
    assert BudgetTracker("p", Budget(5.0)).checks_left(10**9) is None


@pytest.mark.parametrize(
    "bad",
    [
        {"time_s": 0.0},
        {"time_s": 3601.0},
        {"time_s": float("nan")},
        {"checks": 0},
        {"checks": MAX_BUDGET_CHECKS + 1},
        {"iterations": -3},
        {"checks": True},
    ],
)
def test_a_budget_refuses_values_out_of_range(bad: dict[str, object]) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        Budget(**bad)  # type: ignore[arg-type]


def test_no_path_budget_kinds() -> None:
    assert NoPath("p", "budget", "took 2 s of 1 s").budget_kind == "time"  # the legacy form
    assert NoPath("p", "disconnected").budget_kind == ""
    with pytest.raises(ValueError, match="budget_kind"):
        NoPath("p", "budget", budget_kind="patience")
    with pytest.raises(ValueError, match="only reason 'budget'"):
        NoPath("p", "disconnected", budget_kind="work")


def _scenario(case1: Scenario, table: str) -> Scenario:
    import tomllib

    text = (case1.source.read_text(encoding="utf-8") if case1.source else "").split("[planners")[0]
    return parse_scenario(tomllib.loads(text + table), file="budgets.toml")


def test_a_table_sets_the_work_budget_and_a_planner_without_one_refuses_it(
    case1: Scenario,
) -> None:
    sc = _scenario(
        case1,
        '[planners.a]\nkind = "astar"\nbudget_s = 30\nbudget_checks = 5000\n'
        'budget_iterations = 7\n[planners.line]\nkind = "line"\nbudget_checks = 10\n'
        '[planners.prm]\nkind = "ompl"\nplanner = "prm_star"\nbudget_checks = 10\n',
    )
    assert build_planner(sc, "a").budget == Budget(30.0, checks=5000, iterations=7)
    with pytest.raises(ScenarioError, match=r"budgets.toml: planners.line.budget_checks: unknown"):
        build_planner(sc, "line")
    with pytest.raises(ScenarioError, match=r"planners.prm.budget_checks: this ompl planner"):
        build_planner(sc, "prm")

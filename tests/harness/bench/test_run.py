"""The one run: its record against independent measures, its failure words, its hooks."""

from __future__ import annotations

import itertools
import math

import pytest

from harness.bench.run import FAILURES, RunOutcome, TrajectoryCollides, run_once
from harness.core.scenario_file import load_scenario
from planners import (
    NO_PATH_REASONS,
    NoPath,
    PathRejected,
    PlanStats,
    Solution,
    build_planner,
)
from tests.conftest import SCENARIOS
from tests.oracles import scenario_arc_length

#: Case 2's Bezier with 25 samples beside a disc that its re-timed trajectory dips into
#: between two samples (the disc of tests/harness/test_hardening.py).
COARSE = ('[planners.bezier]\nkind = "bezier"', '[planners.bezier]\nkind = "bezier"\nsamples = 25')
SMALL_DISC = '\n[[obstacles]]\nshape = "circle"\ncenter = [39.02, 4.98]\nradius = 0.5\n\n[paper]'


def _scripted(scenario, name: str, error: Exception | None = None, calls=None):  # type: ignore[no-untyped-def]
    """Case 2's Bezier planner under another name, whose solve raises ``error`` or returns the
    Bezier path with made-up statistics, and notes each call in ``calls``."""
    planner = build_planner(scenario, "bezier")
    planner.name = name
    noted = [] if calls is None else calls

    def solve(scenario, *, budget_s, seed):  # type: ignore[no-untyped-def]
        noted.append("solve")
        if error is not None:
            raise error
        path = planner.generate(scenario)
        return Solution(path, PlanStats(0.001, iterations=7, states=3, collision_checks=11))

    planner.solve = solve  # type: ignore[method-assign]
    planner.calls = noted  # type: ignore[attr-defined]
    return planner


def test_the_failure_words_are_the_no_path_reasons_and_four_more() -> None:
    assert (
        *(f"no_path_{r}" for r in NO_PATH_REASONS),
        "path_rejected",
        "trajectory_collides",
        "planning_error",
        "error",
    ) == FAILURES
    assert len(set(FAILURES)) == len(FAILURES)


def test_a_curve_run_records_what_independent_measures_give(case2) -> None:
    outcome = run_once(case2, "bezier", seed=4)
    r = outcome.record
    assert outcome.ok and outcome.error is None and r.success and r.failure == ""
    assert (r.scenario, r.planner, r.kind, r.seed) == ("case2", "bezier", "bezier", 4)
    run = outcome.unwrap()
    xy = run.plan.path.xy
    assert r.samples == len(xy) == 1001

    # Lengths summed point by point with math.dist, the arc length by geomdl.
    def walked(points) -> float:  # type: ignore[no-untyped-def]
        return sum(math.dist(a, b) for a, b in itertools.pairwise(points))

    assert r.length_cm == pytest.approx(walked(xy))
    assert r.joint_length_rad == pytest.approx(walked(run.plan.check.q))
    want = scenario_arc_length(SCENARIOS / "case2.toml", "bezier")
    assert r.arc_length_cm == pytest.approx(want, abs=1e-8)
    assert r.arc_length_cm >= r.length_cm  # a chord never beats its arc
    assert r.min_clearance_cm == run.motion.min_clearance_cm > 0.0
    assert r.motion_time_s == run.trajectory.duration_s > 0.0
    assert 0.0 < r.max_curvature_per_cm < math.inf and r.curvature_sq_integral_per_cm > 0.0
    assert r.plan_time_p25_ms <= r.plan_time_ms <= r.plan_time_p75_ms
    assert r.budget_s == build_planner(case2, "bezier").budget_s
    assert (r.budget_checks, r.budget_iterations) == (0, 0)
    assert set(run.times) == {"planning", "validation", "trajectory"}


def test_a_path_that_leaves_the_free_space_is_a_path_rejected_record(edited_case) -> None:
    sc = load_scenario(edited_case(("[23.0, 23.0], [3.0, 31.0]", "[23.0, 23.0], [22.0, 35.0]")))
    outcome = run_once(sc, "bezier")
    r = outcome.record
    assert not outcome.ok and outcome.result is None and not r.success
    assert r.failure == "path_rejected" and isinstance(outcome.error, PathRejected)
    assert (
        r.failure_detail == str(outcome.error) and "leaves the acceptable area" in r.failure_detail
    )
    # A failed run has no figures, though planning itself finished.
    assert r.samples == 0 and r.iterations == 0
    assert math.isnan(r.length_cm) and math.isnan(r.plan_time_ms)
    with pytest.raises(PathRejected) as raised:
        outcome.unwrap()
    assert raised.value is outcome.error


def test_a_trajectory_that_dips_between_samples_is_a_trajectory_collides_record(
    edited_case,
) -> None:
    sc = load_scenario(edited_case(COARSE, ("\n[paper]", SMALL_DISC)))
    outcome = run_once(sc, "bezier")
    assert outcome.record.failure == "trajectory_collides"
    assert isinstance(outcome.error, TrajectoryCollides)
    assert "re-timed trajectory is not collision-free" in outcome.record.failure_detail


@pytest.mark.parametrize(
    ("error", "failure", "ended"),
    [
        (NoPath("p", "budget", "spent", budget_kind="work"), "no_path_budget", "work"),
        (NoPath("p", "disconnected"), "no_path_disconnected", ""),
        (ValueError("a bug"), "error", ""),
    ],
)
def test_what_the_planner_raises_is_the_record_not_an_exception(
    case2, error: Exception, failure: str, ended: str
) -> None:
    outcome = run_once(case2, "p", planner=_scripted(case2, "p", error))
    r = outcome.record
    assert (r.failure, r.budget_ended, r.success) == (failure, ended, False)
    assert outcome.error is error
    assert r.samples == 0 and math.isnan(r.plan_time_ms)
    if failure == "error":
        assert r.failure_detail == "ValueError: a bug"
    else:
        assert r.failure_detail == str(error)


def test_running_out_of_memory_is_raised() -> None:
    sc = load_scenario(SCENARIOS / "case2.toml")
    with pytest.raises(MemoryError):
        run_once(sc, "p", planner=_scripted(sc, "p", MemoryError()))


def test_hooks_run_before_planning_and_after_every_run(case2) -> None:
    calls: list[str] = []
    seen: list[RunOutcome] = []
    planner = _scripted(case2, "p", calls=calls)

    def before(scenario, p, seed) -> None:  # type: ignore[no-untyped-def]
        assert scenario is case2 and p is planner and seed == 9
        calls.append("pre")

    def after(outcome: RunOutcome) -> None:
        calls.append("post")
        seen.append(outcome)

    outcome = run_once(case2, "p", planner=planner, seed=9, pre_run=[before], post_run=[after])
    assert calls == ["pre", "solve", "post"] and seen == [outcome] and outcome.ok
    r = outcome.record
    assert (r.iterations, r.states, r.collision_checks, r.planner_time_s) == (7, 3, 11, 0.001)

    failing = _scripted(case2, "q", NoPath("q", "budget"))
    failed = run_once(case2, "q", planner=failing, post_run=[after])
    assert seen[-1] is failed and not failed.ok


def test_repeats_time_each_stage_again(case2) -> None:
    planner = _scripted(case2, "p")
    outcome = run_once(case2, "p", planner=planner, repeats=3)
    # One untimed warm-up solve, then three timed ones.
    assert planner.calls == ["solve"] * 4
    assert outcome.unwrap().times["planning"].repeats == 3

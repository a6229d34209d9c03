"""OMPL planners: paths re-checked 10x finer by the numpy checker, never shorter than the
reference, seeded runs that repeat, no path as NoPath, bad tables named by file and field."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from harness.core.certificate import link_displacement_per_rad
from harness.core.collision import clearance
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points
from planners import NoPath, build_planner, check_path, known_kinds
from planners.grid.shortest import ShortestPlanner
from planners.sampling._ompl_adapter import (
    ANYTIME,
    PLANNERS,
    densify,
    run_ompl,
)
from planners.sampling.ompl_planner import DEFAULT_RESOLUTION_CM, OmplPlanner

# Budgets leave room for a loaded 2-core machine; joint space needs more than tip space.
BUDGET_S = {"tip": 0.4, "joint": 1.2}


def _length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def _numpy_recheck(scenario: Scenario, xy: np.ndarray, q: np.ndarray | None) -> float:
    """Smallest clearance [cm] along the path at 10x OMPL's motion resolution, by numpy.

    Tip space: the tip polyline at 1/10 of the resolution, classified by classify_points.
    Joint space: the joint-linear path with no link point moving more than 1/10 of it,
    checked by the joint limits and collision.clearance.
    """
    fine = DEFAULT_RESOLUTION_CM / 10.0
    if q is None:
        pts = densify(xy, fine)
        found = classify_points(scenario, pts)
        bad = found.classes != PointClass.ACCEPTABLE
        assert not bad.any(), f"{bad.sum()} of {len(pts)} re-checked points are not acceptable"
        return float(found.min_clearance.min())
    poses = densify(q, fine / link_displacement_per_rad(scenario.arm))
    assert scenario.arm.within_limits(poses).all()
    return float(clearance(scenario.arm, scenario.obstacles, poses).min())


@pytest.mark.parametrize("space", ["tip", "joint"])
@pytest.mark.parametrize("planner", sorted(PLANNERS))
def test_every_planner_finds_a_path_clear_at_ten_times_finer_resolution(
    case1: Scenario, planner: str, space: str
) -> None:
    simplify = planner in {"bit_star", "rrt_connect"}  # both settings are exercised
    sol = OmplPlanner("o", planner=planner, space=space, simplify=simplify).solve(
        case1, budget_s=BUDGET_S[space], seed=3
    )
    path, stats = sol.path, sol.stats
    np.testing.assert_allclose(path.xy[0], case1.start, atol=1e-9)
    np.testing.assert_allclose(path.xy[-1], case1.goal, atol=1e-9)
    assert (path.q is None) == (space == "tip")
    # Clear at 10x finer resolution: the 0.01 cm safety gap absorbs the dip between checks.
    assert _numpy_recheck(case1, path.xy, path.q) > 0.0
    check_path(case1, "o", path)
    assert stats.collision_checks > 0 and stats.states > 0
    assert not stats.deterministic
    assert (stats.extra["simplification_time_s"] > 0.0) == simplify
    if planner in ANYTIME:
        times, lengths = np.array(stats.history).T
        assert np.all(np.diff(times) > 0.0)
        if not simplify:
            assert lengths[-1] == pytest.approx(_length(path.xy), abs=1e-6)
        if space == "tip":  # OMPL's cost is the tip length: its best only improves
            assert np.all(np.diff(lengths) <= 1e-9)
    else:
        assert stats.history == ()


def test_simplification_never_lengthens_a_tip_path(case2: Scenario) -> None:
    # In tip space OMPL's cost is the tip length, so its simplifier can only shorten it.
    sol = OmplPlanner("o", planner="rrt_connect", simplify=True).solve(case2, budget_s=1, seed=5)
    before = sol.stats.extra["length_before_simplification_cm"]
    assert _length(sol.path.xy) <= before + 1e-9
    assert sol.stats.extra["simplification_checks"] > 0


@pytest.mark.parametrize("case_name", ["case1", "case2"])
def test_bit_star_with_a_long_budget_is_never_shorter_than_the_reference(
    case_name: str, request: pytest.FixtureRequest
) -> None:
    scenario = request.getfixturevalue(case_name)
    # Both keep the same safety gap, so both plan in the same free set.
    bit_planner = OmplPlanner("bit", planner="bit_star", simplify=True)
    ref = ShortestPlanner("shortest", safety_cm=bit_planner.safety_cm).solve(
        scenario, budget_s=60.0, seed=0
    )
    ref_len = _length(ref.path.xy)
    bit = bit_planner.solve(scenario, budget_s=2.0, seed=11)
    assert _numpy_recheck(scenario, bit.path.xy, None) > 0.0
    # 0.01 cm is the reference's stated convergence; OMPL gets within about 0.1 % of it.
    assert _length(bit.path.xy) >= ref_len - 0.01
    assert _length(bit.path.xy) <= 1.01 * ref_len


def test_rrt_connect_repeats_exactly_for_a_seed(case2: Scenario) -> None:
    # RRT-Connect stops at its first solution, so a time budget does not cut it.
    p = OmplPlanner("o", planner="rrt_connect", simplify=False)
    a, b = (p.solve(case2, budget_s=5.0, seed=7) for _ in range(2))
    c = p.solve(case2, budget_s=5.0, seed=8)
    np.testing.assert_array_equal(a.path.xy, b.path.xy)
    assert a.stats.collision_checks == b.stats.collision_checks
    assert a.path.xy.shape != c.path.xy.shape or not np.array_equal(a.path.xy, c.path.xy)


@pytest.mark.parametrize("planner", ["rrt_star", "informed_rrt_star", "bit_star"])
def test_anytime_planners_repeat_for_a_seed_when_cut_by_checks(
    case1: Scenario, planner: str
) -> None:
    # Under a time budget an anytime run depends on the machine's speed; cut by a number of
    # state checks instead, the same seed gives the same path (and another seed another),
    # and the same history of lengths: its slices end on counts too.
    def run(seed: int) -> tuple[np.ndarray, list[float]]:
        r = run_ompl(
            case1, planner=planner, space="tip", resolution_cm=0.1, budget_s=60.0,
            seed=seed, simplify=False, max_checks=40_000,
        )  # fmt: skip
        assert r.solved and r.checks >= 40_000
        times = [t for t, _ in r.history]
        assert len(times) > 10 and np.all(np.diff(times) > 0.0)
        assert times[-1] <= r.solve_time_s
        return r.vertices, [length for _, length in r.history]

    first, lengths = run(1)
    again, lengths_again = run(1)
    np.testing.assert_array_equal(first, again)
    assert lengths == lengths_again
    other, _ = run(2)
    assert other.shape != first.shape or not np.array_equal(other, first)


def test_max_checks_refuses_prm_star(case1: Scenario) -> None:
    with pytest.raises(ValueError, match="prm_star"):
        run_ompl(
            case1, planner="prm_star", space="tip", resolution_cm=0.1, budget_s=1.0,
            seed=0, simplify=False, max_checks=10,
        )  # fmt: skip


FIRST_OBSTACLE = "[[obstacles]]                        # obstacle 1 of Table 1"
WALL = """[[obstacles]]                        # a wall across the workspace at 45 degrees
shape = "rectangle"
center = [24.75, 24.75]
size = [40.0, 1.0]
angle = 0.7853981633974483

[[obstacles]]                        # obstacle 1 of Table 1"""


@pytest.mark.parametrize("space", ["tip", "joint"])
def test_a_wall_between_start_and_goal_is_no_path_for_budget(
    edited_case: Callable[..., Path], space: str
) -> None:
    scenario = load_scenario(edited_case((FIRST_OBSTACLE, WALL)))
    # The wall cuts the free space in two: the reference proves it; OMPL can only run out.
    with pytest.raises(NoPath, match="disconnected"):
        ShortestPlanner("shortest").solve(scenario, budget_s=60.0, seed=0)
    with pytest.raises(NoPath) as err:
        OmplPlanner("o", planner="rrt_connect", space=space).solve(scenario, budget_s=0.2, seed=0)
    assert err.value.reason == "budget"
    assert "no exact solution" in str(err.value)


TABLE = '[planners.sampled]\nkind = "ompl"\n{body}\n\n[planners.bezier]'


def _with_table(edited_case: Callable[..., Path], body: str) -> Scenario:
    path = edited_case(("[planners.bezier]", TABLE.format(body=body)))
    return load_scenario(path)


def test_a_table_builds_the_planner_it_names(edited_case: Callable[..., Path]) -> None:
    assert "ompl" in known_kinds()
    sc = _with_table(
        edited_case,
        'planner = "bit_star"\nspace = "joint"\nsimplify = false\nresolution_cm = 0.2\n'
        "budget_s = 0.5\nseeds = 25",
    )
    p = build_planner(sc, "sampled")
    assert isinstance(p, OmplPlanner)
    assert p.inputs() == {
        "planner": "bit_star", "space": "joint", "simplify": False, "resolution_cm": 0.2,
        "safety_cm": 0.01,
    }  # fmt: skip
    assert (p.budget_s, p.seeds) == (0.5, 25)


def test_densify_keeps_vertices_and_bounds_the_step() -> None:
    v = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 4.5]])
    d = densify(v, 0.3)
    assert np.hypot(*np.diff(d, axis=0).T).max() <= 0.3 + 1e-12
    for vertex in v:
        assert np.min(np.hypot(*(d - vertex).T)) == 0.0
    assert len(d) == 1 + math.ceil(5.0 / 0.3) + math.ceil(0.5 / 0.3)

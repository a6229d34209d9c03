"""The reference planner: exact where geometry gives the answer, never beaten, grid-free."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.core.workspace import PointClass, classify_points
from planners import NoPath, build_planner
from planners.grid.shortest import resample, shortest_path


def _dense(xy: np.ndarray, step: float = 0.005) -> np.ndarray:
    """The polyline's points every ``step`` cm, to re-check with the numpy classifier."""
    seg = np.diff(xy, axis=0)
    n = np.maximum(np.ceil(np.hypot(*seg.T) / step).astype(int), 1)
    parts = [xy[k] + np.linspace(0, 1, n[k] + 1)[:, None] * seg[k] for k in range(len(seg))]
    return np.concatenate(parts)


def _length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def test_with_nothing_in_the_way_it_is_the_straight_line(make_scenario) -> None:
    sc = make_scenario((45.0, 10.0), (20.0, 40.0))
    found = shortest_path(sc)
    assert found.length_cm == pytest.approx(math.dist(sc.start, sc.goal), abs=1e-9)


def test_round_the_inner_zone_it_is_the_tangent_arc_tangent_geodesic(make_scenario) -> None:
    # No obstacle; the joint-limit ring R < 20 cm blocks the straight line (which passes 1 cm
    # from the base). The geodesic: tangent, arc of radius 20 over the top, tangent.
    sc = make_scenario((35.0, 1.0), (-35.0, 1.0), shoulder=(-3.2, 6.4))
    r0 = sc.arm.effective_inner_radius
    d = math.hypot(35.0, 1.0)
    wrap = math.pi - 2.0 * math.atan2(1.0, 35.0) - 2.0 * math.acos(r0 / d)
    exact = 2.0 * math.sqrt(d * d - r0 * r0) + r0 * wrap
    found = shortest_path(sc)
    assert found.length_cm == pytest.approx(exact, abs=0.01)
    assert found.length_cm > exact - 1e-6  # never shorter than the true minimum


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_paper_cases_are_free_when_densely_rechecked_and_beat_every_other_path(
    request, case: str
) -> None:
    sc = request.getfixturevalue(case)
    found = shortest_path(sc)
    dense = _dense(found.xy)
    c = classify_points(sc, dense)
    assert np.all(c.classes == PointClass.ACCEPTABLE)
    assert c.min_clearance.min() > 0.0
    # Alternatives, each densely checked free: the paper's Bezier and the grid route.
    bezier = build_planner(sc, "bezier").generate(sc).xy
    assert np.all(classify_points(sc, _dense(bezier, 0.05)).classes == PointClass.ACCEPTABLE)
    assert found.length_cm < _length(bezier)
    assert found.length_cm < found.grid_length_cm
    assert found.length_cm <= found.pulled_length_cm
    assert found.length_cm > math.dist(sc.start, sc.goal)


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_the_length_does_not_depend_on_the_grid(request, case: str) -> None:
    sc = request.getfixturevalue(case)
    coarse, fine = shortest_path(sc, resolution_cm=1.0), shortest_path(sc, resolution_cm=0.5)
    assert abs(coarse.length_cm - fine.length_cm) <= 0.01
    assert abs(coarse.grid_length_cm - fine.grid_length_cm) > 0.05  # the grids did differ


def test_a_clearance_margin_is_kept_and_costs_length(edited_case) -> None:
    from harness.core.scenario_file import load_scenario

    edit = ("min_clearance_cm = 0.0", "min_clearance_cm = 0.5")
    sc = load_scenario(edited_case(edit, name="margin.toml"))
    loose = load_scenario(edited_case(name="loose.toml"))
    found = shortest_path(sc)
    c = classify_points(sc, _dense(found.xy, 0.01))
    assert c.min_clearance.min() >= 0.5
    assert found.length_cm > shortest_path(loose).length_cm


def test_a_wall_between_start_and_goal_is_no_path_disconnected(make_scenario) -> None:
    wall = (
        '[[obstacles]]\nshape = "rectangle"\ncenter = [17.5, 30.31]\nsize = [40.0, 1.0]\n'
        f"angle = {math.pi / 3}\n"
    )
    sc = make_scenario((49.0, 2.0), (1.0, 45.0), wall)
    with pytest.raises(NoPath) as err:
        build_planner(sc, "shortest").solve(sc, budget_s=5.0, seed=0)
    assert err.value.reason == "disconnected"
    assert "no path: disconnected" in str(err.value)


def test_the_planner_returns_a_resampled_path_and_its_statistics(case1) -> None:
    sc = case1
    planner = build_planner(sc, "shortest") if "shortest" in sc.planners else None
    if planner is None:
        from planners.grid.shortest import ShortestPlanner

        planner = ShortestPlanner("shortest")
    sol = planner.solve(sc, budget_s=5.0, seed=0)
    xy = sol.path.xy
    np.testing.assert_allclose(xy[[0, -1]], [sc.start, sc.goal], atol=1e-9)
    assert np.diff(sol.path.u).max() <= 0.1 + 1e-9
    assert _length(xy) == pytest.approx(sol.stats.extra["taut_length_cm"], abs=1e-9)
    assert sol.stats.deterministic and sol.stats.collision_checks > 0


def test_the_command_line_says_no_path_and_writes_nothing(make_scenario, tmp_path, capsys) -> None:
    from harness.cli import main

    wall = (
        '[[obstacles]]\nshape = "rectangle"\ncenter = [17.5, 30.31]\nsize = [40.0, 1.0]\n'
        f"angle = {math.pi / 3}\n"
    )
    sc = make_scenario((49.0, 2.0), (1.0, 45.0), wall, name="walled")
    out = tmp_path / "out"
    code = main(["plan", str(sc.source), "--planner", "shortest", "--out", str(out)])
    assert code != 0
    err = capsys.readouterr().err
    assert "walled/shortest: no path: disconnected" in err
    assert not out.exists()


def test_a_budget_too_small_is_no_path_budget(case1) -> None:
    with pytest.raises(NoPath) as err:
        build_planner(case1, "shortest").solve(case1, budget_s=1e-9, seed=0)
    assert err.value.reason == "budget"


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_every_free_perturbation_of_the_path_is_longer(request, case: str) -> None:
    from planners.grid._freespace import FreeSpace

    sc = request.getfixturevalue(case)
    found = shortest_path(sc)
    u, xy = resample(found.xy, 0.25)
    s = u / u[-1]
    oracle = FreeSpace(sc, found.margin_cm, compiled=False)  # the numpy classifier
    rng = np.random.default_rng(0)
    tried = free = 0
    for _ in range(60):
        # A smooth bump, zero at both ends, of random place, width, height and direction.
        centre, width = rng.uniform(0.1, 0.9), rng.uniform(0.02, 0.3)
        bump = np.exp(-(((s - centre) / width) ** 2)) * np.sin(np.pi * s)
        direction = rng.normal(size=2)
        alt = xy + rng.uniform(0.02, 1.0) * bump[:, None] * direction / np.hypot(*direction)
        tried += 1
        if oracle.free(_dense(alt, 0.02)).all():
            free += 1
            assert _length(alt) > found.length_cm
    assert free >= 5, f"only {free} of {tried} perturbations were free"


def test_a_margin_that_closes_every_route_is_no_path_clearance(edited_case) -> None:
    from harness.core.scenario_file import load_scenario

    # Case 2's goal pose is 0.918 cm from obstacle 3: a 0.9 cm margin still admits the goal
    # itself, but no route to it.
    sc = load_scenario(edited_case(("min_clearance_cm = 0.0", "min_clearance_cm = 0.9")))
    with pytest.raises(NoPath) as err:
        build_planner(sc, "shortest").solve(sc, budget_s=10.0, seed=0)
    assert err.value.reason == "clearance"
    assert "min_clearance_cm = 0.9" in str(err.value)


def test_on_random_scenes_it_is_free_and_never_beaten_by_theta_star(case1) -> None:
    import dataclasses

    from harness.core.geometry import Circle, Rectangle
    from planners.grid.theta_star import ThetaStarPlanner

    rng = np.random.default_rng(1)
    solved = 0
    for _ in range(8):
        obstacles = []
        for _ in range(int(rng.integers(2, 6))):
            c = tuple(rng.uniform([-45.0, 5.0], [45.0, 48.0]))
            if rng.random() < 0.5:
                obstacles.append(Circle(c, float(rng.uniform(1.0, 5.0))))
            else:
                size = (float(rng.uniform(1.0, 8.0)), float(rng.uniform(1.0, 8.0)))
                obstacles.append(Rectangle(c, size, float(rng.uniform(0.0, 3.0))))
        sc = dataclasses.replace(case1, obstacles=tuple(obstacles))
        pts = rng.uniform([-50.0, 0.0], [50.0, 50.0], (400, 2))
        found = classify_points(sc, pts)
        ends = pts[(found.classes == PointClass.ACCEPTABLE) & (found.min_clearance > 0.05)]
        sc = dataclasses.replace(sc, start=tuple(ends[0]), goal=tuple(ends[1]))
        try:
            path = shortest_path(sc)
        except NoPath:
            with pytest.raises(NoPath):
                ThetaStarPlanner("theta").solve(sc, budget_s=30.0, seed=0)
            continue
        solved += 1
        c = classify_points(sc, _dense(path.xy, 0.01))
        assert np.all(c.classes == PointClass.ACCEPTABLE) and c.min_clearance.min() > 0.0
        other = ThetaStarPlanner("theta").solve(sc, budget_s=30.0, seed=0).path.xy
        assert np.all(classify_points(sc, _dense(other, 0.05)).classes == PointClass.ACCEPTABLE)
        assert path.length_cm <= _length(other) + 1e-9
    assert solved >= 4


def test_clutter_that_outlasts_the_lazy_rounds_is_no_path_not_an_error() -> None:
    """Default suite's cluttered_00024 (seed 20261214) has more failing grid edges than the
    20 lazy rounds remove, which used to raise PlanningError. No route exists: on a 0.05 cm
    grid of the numpy classifier (finer than the 0.078 cm thinnest wall, so 4-connected
    labels cannot leak through it) the goal's free component is enclosed in a window that
    the start lies outside of."""
    from pathlib import Path

    from scipy import ndimage

    from harness.core.scenario_file import load_scenario

    sc = load_scenario(Path(__file__).parents[2] / "data" / "default_cluttered_00024.toml")
    step = 0.05
    x = np.arange(-28.0, -12.0 + 1e-9, step)
    y = np.arange(6.0, 24.0 + 1e-9, step)
    gx, gy = np.meshgrid(x, y)
    found = classify_points(sc, np.c_[gx.ravel(), gy.ravel()])
    labels, _ = ndimage.label((found.classes == PointClass.ACCEPTABLE).reshape(gx.shape))
    goal = labels[round((sc.goal[1] - y[0]) / step), round((sc.goal[0] - x[0]) / step)]
    rim = np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])
    assert goal and goal not in rim
    assert not (x[0] <= sc.start[0] <= x[-1] and y[0] <= sc.start[1] <= y[-1])
    with pytest.raises(NoPath) as info:
        build_planner(sc, "shortest").solve(sc, budget_s=60, seed=0)
    assert info.value.reason == "disconnected"


@pytest.mark.parametrize(
    "name", ["rectangles_00011", "polygons_00012", "dense_00014", "thick_links_00030"]
)
def test_generated_scenes_whose_taut_path_once_cut_a_corner_are_solved_free(name: str) -> None:
    """Default-suite scenes (seed 20261214) on which the refinement's hull chords cut a sharp
    forbidden corner between profile samples and shortest raised PlanningError: the path is
    found, its tip is acceptable every 0.005 cm, and its joint motion through IK poses every
    0.02 cm is certified clear by harness.core.certificate."""
    from pathlib import Path

    from harness.core.certificate import certify_joint_path
    from harness.core.kinematics import inverse_kinematics
    from harness.core.scenario_file import load_scenario

    sc = load_scenario(Path(__file__).parents[2] / "data" / f"default_{name}.toml")
    xy = build_planner(sc, "shortest").solve(sc, budget_s=60, seed=0).path.xy
    assert np.allclose(xy[0], sc.start) and np.allclose(xy[-1], sc.goal)
    dense = classify_points(sc, _dense(xy))
    assert np.all(dense.classes == PointClass.ACCEPTABLE)
    assert dense.min_clearance.min() >= sc.min_clearance_cm
    q = inverse_kinematics(sc.arm, _dense(xy, 0.02))
    cert = certify_joint_path(sc.arm, sc.obstacles, q, margin_cm=sc.min_clearance_cm)
    assert cert.ok, cert.reason
    assert _length(xy) > math.dist(sc.start, sc.goal)


def test_a_refinement_that_fails_verification_is_rerun_finer(case1, monkeypatch) -> None:
    """The first refinement is made to cut straight through the obstacle: the rerun, four
    times finer, gives the same free path as an undisturbed run; cutting twice is an error."""
    from planners import PlanningError
    from planners.grid import shortest
    from planners.grid._taut import Taut

    expected = shortest_path(case1)
    real = shortest.tighten
    seen: list[float] = []

    def cut_first(space, xy, settings):
        seen.append(settings.check_step_cm)
        if len(seen) == 1:
            return Taut(np.asarray([xy[0], xy[-1]]), 1, 0)
        return real(space, xy, settings)

    monkeypatch.setattr(shortest, "tighten", cut_first)
    found = shortest_path(case1)
    assert seen == [0.05, 0.05 / 4]
    assert np.all(classify_points(case1, _dense(found.xy)).classes == PointClass.ACCEPTABLE)
    assert found.length_cm == pytest.approx(expected.length_cm, abs=1e-3)

    monkeypatch.setattr(shortest, "tighten", lambda space, xy, s: Taut(xy[[0, -1]], 1, 0))
    with pytest.raises(PlanningError, match="no taut path is free at the verification resolution"):
        shortest_path(case1)

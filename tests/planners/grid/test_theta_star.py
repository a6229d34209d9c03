"""Theta*: straight where nothing is in the way, between A* and the reference elsewhere."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from harness.core.workspace import PointClass
from planners import check_path
from planners.grid.astar import AStarPlanner
from planners.grid.shortest import shortest_path
from planners.grid.theta_star import ThetaStarPlanner
from tests.oracles import classify_loop


def _length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def test_with_nothing_in_the_way_it_is_the_straight_line(make_scenario) -> None:
    sc = make_scenario((45.0, 10.0), (20.0, 40.0))
    sol = ThetaStarPlanner("theta").solve(sc, budget_s=10.0, seed=0)
    assert _length(sol.path.xy) == pytest.approx(math.dist(sc.start, sc.goal), abs=1e-9)
    assert sol.stats.extra["vertices"] == 2


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_it_lies_between_the_reference_and_a_star_and_is_free(request, case: str) -> None:
    sc = request.getfixturevalue(case)
    sol = ThetaStarPlanner("theta").solve(sc, budget_s=10.0, seed=0)
    length = _length(sol.path.xy)
    astar = _length(AStarPlanner("astar").solve(sc, budget_s=10.0, seed=0).path.xy)
    assert shortest_path(sc).length_cm < length < astar
    assert check_path(sc, "theta", sol.path).min_clearance_cm > 0.0
    xy = sol.path.xy
    fine = np.concatenate([np.linspace(a, b, 11)[:-1] for a, b in itertools.pairwise(xy)])
    assert all(classify_loop(sc, x, y)[0] == PointClass.ACCEPTABLE for x, y in fine[::3])

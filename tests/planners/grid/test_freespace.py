"""The grid planners' free-space test: the compiled checker equals the numpy classifier, the
boundary of the margin rule included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points
from planners.grid._freespace import FreeSpace
from tests.conftest import SCENARIOS
from tests.harness.core.margin_edge import EDGE_OBSTACLES, EDGE_TIP, edge_scenario


def _oracle(scenario, xy, margin):
    """The free rule from the numpy classifier and the workspace rectangle."""
    found = classify_points(scenario, xy)
    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
    ok = inside & (found.classes == PointClass.ACCEPTABLE)
    c = found.min_clearance
    return ok & ((c >= margin) if margin > 0 else (c > 0)), c


@pytest.mark.parametrize("name", ["case1", "case2", "shapes"])
@pytest.mark.parametrize("margin", [0.0, 0.7])
def test_compiled_kernel_equals_the_numpy_classifier(name: str, margin: float) -> None:
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    xy = np.random.default_rng(0).uniform([-52.0, -2.0], [52.0, 52.0], (40_000, 2))
    want, c = _oracle(scenario, xy, margin)
    # Points within 1e-9 cm of a threshold may round either way; none should be that close.
    assert np.nanmin(np.abs(c - margin)) > 1e-9
    got = FreeSpace(scenario, margin).free(xy)
    assert FreeSpace(scenario, margin)._checker is not None
    np.testing.assert_array_equal(got, want)
    assert 0 < got.sum() < len(xy)


def test_segments_are_free_only_when_every_sample_is(case2) -> None:
    space = FreeSpace(case2, 0.0)
    a = np.array([[49.0, 2.0], [49.0, 2.0]])
    b = np.array([[44.0, 6.0], [1.0, 45.0]])  # the second crosses the obstacles
    ok = space.segments_free(a, b, 0.1)
    pts = [a[i] + np.linspace(0, 1, 2001)[:, None] * (b[i] - a[i]) for i in range(2)]
    assert ok.tolist() == [bool(space.free(p).all()) for p in pts] == [True, False]


@pytest.mark.parametrize("name", ["case1", "shapes"])
def test_compiled_segment_tests_and_bisection_equal_the_numpy_path(name: str) -> None:
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    rng = np.random.default_rng(3)
    a = rng.uniform([-50.0, 0.0], [50.0, 50.0], (300, 2))
    b = a + rng.normal(scale=4.0, size=a.shape)
    fast, slow = FreeSpace(scenario, 0.2), FreeSpace(scenario, 0.2, compiled=False)
    np.testing.assert_array_equal(fast.segments_free(a, b, 0.05), slow.segments_free(a, b, 0.05))
    # Rays from a blocked point to a free one, bisected the same way by both.
    free = slow.free(a)
    lo_pts, hi_pts = a[~free][:40], a[free][:40]
    k = min(len(lo_pts), len(hi_pts))
    d = hi_pts[:k] - lo_pts[:k]
    lo, hi = np.zeros(k), np.ones(k)
    got = fast.bisect(lo_pts[:k], d, lo, hi, 12)
    want = slow.bisect(lo_pts[:k], d, lo, hi, 12)
    np.testing.assert_array_equal(got, want)
    assert np.all(slow.free(lo_pts[:k] + got[:, None] * d))


@pytest.mark.parametrize("margin", [0.0, 2.5, math.nextafter(2.5, math.inf)])
@pytest.mark.parametrize("case", sorted(EDGE_OBSTACLES))
def test_the_margin_rule_at_its_boundary_in_both_paths(case: str, margin: float) -> None:
    obstacle, clearance = EDGE_OBSTACLES[case]
    scenario = edge_scenario(obstacle)
    tip = np.array([EDGE_TIP])
    assert classify_points(scenario, tip).min_clearance[0] == clearance
    # The rule: touching is a collision, a clearance of exactly the margin is free.
    free = clearance == 2.5 and margin <= 2.5
    assert bool(FreeSpace(scenario, margin).free(tip)[0]) is free
    assert bool(FreeSpace(scenario, margin, compiled=False).free(tip)[0]) is free

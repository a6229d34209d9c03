"""Polyline length and discrete curvature, against hand-worked paths and sampled circles."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from harness.core.polyline import discrete_curvature, polyline_length, simplify_polyline


def test_length_sums_the_segments() -> None:
    # A 3-4-5 triangle walked along two sides, then one point alone.
    assert polyline_length([[0.0, 0.0], [3.0, 4.0], [3.0, 0.0]]) == pytest.approx(9.0)
    assert polyline_length(np.array([[1.0, 2.0]])) == 0.0
    rng = np.random.default_rng(7)
    pts = rng.uniform(-50.0, 50.0, size=(40, 2))
    want = sum(math.dist(a, b) for a, b in itertools.pairwise(pts))
    assert polyline_length(pts) == pytest.approx(want, rel=1e-12)


def test_curvature_of_a_sampled_circle_is_its_inverse_radius() -> None:
    r = 7.0
    t = np.linspace(0.0, np.pi, 2001)
    kmax, integral = discrete_curvature(np.stack([r * np.cos(t), r * np.sin(t)], axis=1))
    assert kmax == pytest.approx(1.0 / r, rel=1e-4)
    # The integral of k^2 over the arc length pi r is pi / r.
    assert integral == pytest.approx(np.pi / r, rel=1e-3)


def test_a_corner_counts_its_turn_over_the_mean_segment_length() -> None:
    # A right angle between a 1 cm and a 3 cm segment: turn pi/2 over a mean length of 2 cm.
    kmax, integral = discrete_curvature([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]])
    assert kmax == pytest.approx((np.pi / 2) / 2.0)
    assert integral == pytest.approx(((np.pi / 2) / 2.0) ** 2 * 2.0)
    # Going back the way it came is the largest turn, pi.
    assert discrete_curvature([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]).max_per_cm == pytest.approx(
        np.pi
    )


def test_straight_paths_and_repeated_points_have_no_curvature() -> None:
    assert discrete_curvature(np.array([[0.0, 0.0], [1.0, 1.0], [3.0, 3.0]])) == (0.0, 0.0)
    assert discrete_curvature(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 0.0]])) == (
        0.0,
        0.0,
    )
    assert discrete_curvature(np.array([[0.0, 0.0], [1.0, 0.0]])) == (0.0, 0.0)


def _farthest_from(points: np.ndarray, vertices: np.ndarray) -> float:
    """The oracle: each point's distance to the nearest segment of ``vertices``, by a loop
    over the segments; the largest of them."""
    best = np.full(len(points), math.inf)
    for a, b in itertools.pairwise(vertices):
        ab = b - a
        t = np.zeros(len(points)) if not ab.any() else (points - a) @ ab / (ab @ ab)
        foot = a + np.clip(t, 0.0, 1.0)[:, None] * ab
        best = np.minimum(best, np.linalg.norm(points - foot, axis=1))
    return float(best.max())


@pytest.mark.parametrize("seed", range(20))
def test_a_simplified_path_keeps_every_sample_within_the_tolerance(seed) -> None:
    rng = np.random.default_rng(seed)
    # Random walks of many scales: some steps shorter than the tolerance, some far longer.
    points = np.cumsum(rng.normal(scale=rng.choice([0.002, 0.05, 2.0]), size=(300, 2)), axis=0)
    kept = simplify_polyline(points, 0.01)
    assert _farthest_from(points, kept) <= 0.01 + 1e-12
    np.testing.assert_array_equal(kept[[0, -1]], points[[0, -1]])
    # The vertices are samples of the path, in order.
    index = [int(np.flatnonzero((points == v).all(axis=1))[0]) for v in kept]
    assert index == sorted(index)


def test_a_densely_sampled_arc_needs_few_vertices_and_a_line_two() -> None:
    t = np.linspace(0.0, math.pi / 2, 1001)
    arc = 20.0 * np.column_stack([np.cos(t), np.sin(t)])
    kept = simplify_polyline(arc, 0.01)
    # A chord of a 20 cm circle strays by r (1 - cos(dt/2)): 0.01 cm allows dt 0.063, so
    # 25 chords would do; Douglas-Peucker's greedy splits stay within twice that.
    assert len(kept) <= 2 * math.ceil((math.pi / 2) / 0.063) + 1
    assert _farthest_from(arc, kept) <= 0.01
    line = np.column_stack([np.linspace(0, 50, 201), np.linspace(3, 40, 201)])
    assert len(simplify_polyline(line, 1e-9)) == 2


def test_a_bad_shape_or_tolerance_is_refused() -> None:
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        simplify_polyline(np.zeros((5, 3)), 0.01)
    with pytest.raises(ValueError, match="tolerance"):
        simplify_polyline(np.zeros((5, 2)), -1.0)

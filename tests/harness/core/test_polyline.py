"""Polyline length and discrete curvature, against hand-worked paths and sampled circles."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from harness.core.polyline import discrete_curvature, polyline_length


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

"""The time law's not-a-knot spline is scipy's CubicSpline, values and derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from harness.core.spline import NotAKnotSpline


@pytest.mark.parametrize("n", [2, 3, 4, 5, 17, 400])
@pytest.mark.parametrize("seed", range(5))
def test_values_and_derivatives_equal_scipys_cubic_spline(n: int, seed: int) -> None:
    rng = np.random.default_rng(1000 * n + seed)
    # Uneven spacing, some steps a thousand times shorter than others, as on a real path.
    x = np.cumsum(rng.uniform(0.001, 1.0, n))
    y = rng.normal(size=(n, 2)) * [1.0, 30.0]
    ours, theirs = NotAKnotSpline(x, y), CubicSpline(x, y, axis=0)
    s = np.concatenate([x, rng.uniform(x[0] - 0.1, x[-1] + 0.1, 300)])
    for nu in (0, 1, 2):
        expected = theirs(s, nu)
        # Round-off only: relative to the largest value (or, where that is zero, as for the
        # second derivative of a line, to the size a derivative of that order could have).
        atol = 1e-12 * max(np.abs(expected).max(), np.abs(y).max() / np.diff(x).min() ** nu)
        np.testing.assert_allclose(ours(s, nu), expected, rtol=0, atol=atol)


def test_a_scalar_query_gives_one_row() -> None:
    x = np.array([0.0, 1.0, 3.0, 4.0])
    y = np.column_stack([x**3, -x])
    spline = NotAKnotSpline(x, y)
    assert spline(2.0).shape == (2,)
    # Four samples of a cubic: not-a-knot reproduces it exactly.
    np.testing.assert_allclose(spline(2.0), [8.0, -2.0], atol=1e-12)
    np.testing.assert_allclose(spline(2.0, 2), [12.0, 0.0], atol=1e-10)


def test_bad_samples_are_refused() -> None:
    with pytest.raises(ValueError, match="strictly increasing"):
        NotAKnotSpline(np.array([0.0, 1.0, 1.0]), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="derivative order"):
        NotAKnotSpline(np.array([0.0, 1.0]), np.zeros((2, 2)))(0.5, 3)

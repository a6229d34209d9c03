"""The not-a-knot cubic spline the time law puts through a path's joint samples, in numpy.

It is the interpolant of ``scipy.interpolate.CubicSpline(x, y, axis=0)`` with its default
boundary condition (the third derivative continuous at the second and the second-last
sample): a straight line through two samples, the parabola through three, and otherwise C2
cubics whose slopes solve one tridiagonal system. It lives here because importing
``scipy.interpolate`` costs more than half a second, which a one-curve ``harness plan`` would
spend on this one spline; ``tests/harness/core/test_spline.py`` holds it to scipy's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["NotAKnotSpline"]

FloatArray = NDArray[np.float64]


def _slopes(x: FloatArray, y: FloatArray) -> FloatArray:
    """The first derivative of the spline at every sample, shape (N, K)."""
    h = np.diff(x)
    d = np.diff(y, axis=0) / h[:, None]
    n = x.size
    if n == 2:
        return np.repeat(d, 2, axis=0)
    if n == 3:
        # Not-a-knot on three samples: the parabola through them.
        a = np.array([[1.0, 1.0, 0.0], [h[1], 2.0 * (h[0] + h[1]), h[0]], [0.0, 1.0, 1.0]])
        b = np.stack([2.0 * d[0], 3.0 * (h[0] * d[1] + h[1] * d[0]), 2.0 * d[1]])
        return np.asarray(np.linalg.solve(a, b), dtype=float)
    lower = np.empty(n)  # coefficient of m[i-1] in row i
    diag = np.empty(n)
    upper = np.empty(n)  # coefficient of m[i+1] in row i
    rhs = np.empty_like(y)
    lower[1:-1], diag[1:-1], upper[1:-1] = h[1:], 2.0 * (h[:-1] + h[1:]), h[:-1]
    rhs[1:-1] = 3.0 * (h[1:, None] * d[:-1] + h[:-1, None] * d[1:])
    first, last = h[0] + h[1], h[-1] + h[-2]
    diag[0], upper[0] = h[1], first
    rhs[0] = ((h[0] + 2.0 * first) * h[1] * d[0] + h[0] ** 2 * d[1]) / first
    lower[-1], diag[-1] = last, h[-2]
    rhs[-1] = (h[-1] ** 2 * d[-2] + (2.0 * last + h[-1]) * h[-2] * d[-1]) / last
    # Thomas elimination: after the first row's, every pivot is at least the sum of the two
    # spacings beside it, so no pivoting is needed.
    lo, di, up = lower.tolist(), diag.tolist(), upper.tolist()
    cols = [rhs[:, k].tolist() for k in range(rhs.shape[1])]
    for i in range(1, n):
        w = lo[i] / di[i - 1]
        di[i] -= w * up[i - 1]
        for r in cols:
            r[i] -= w * r[i - 1]
    for r in cols:
        r[-1] /= di[-1]
        for i in range(n - 2, -1, -1):
            r[i] = (r[i] - up[i] * r[i + 1]) / di[i]
    m = np.array(cols, dtype=float).T
    return m


class NotAKnotSpline:
    """A cubic spline through samples ``(x[i], y[i])``, vectorised over the columns of y.

    Args:
        x: strictly increasing sample positions, shape (N,), N >= 2.
        y: sample values, shape (N, K).
    """

    def __init__(self, x: FloatArray, y: FloatArray) -> None:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.size < 2 or y.shape[0] != x.size:
            raise ValueError(f"need x of shape (N,), N >= 2, and y of shape (N, K); got {y.shape}")
        if not np.all(np.diff(x) > 0.0):
            raise ValueError("x must be strictly increasing")
        h = np.diff(x)[:, None]
        d = np.diff(y, axis=0) / h
        m = _slopes(x, y)
        self.x = x
        # Per interval: y + c1 t + c2 t^2 + c3 t^3 with t = s - x[i].
        self._c0 = y[:-1]
        self._c1 = m[:-1]
        self._c2 = (3.0 * d - 2.0 * m[:-1] - m[1:]) / h
        self._c3 = (m[:-1] + m[1:] - 2.0 * d) / h**2

    def __call__(self, s: FloatArray | float, nu: int = 0) -> FloatArray:
        """The spline's value (``nu`` = 0) or its first or second derivative at ``s``.

        Outside [x[0], x[-1]] the end cubics go on, as scipy's default extrapolation does.

        Returns:
            Shape (K,) for a scalar ``s``, else s.shape + (K,).
        """
        s_arr = np.asarray(s, dtype=float)
        flat = s_arr.reshape(-1)
        i = np.clip(np.searchsorted(self.x, flat, side="right") - 1, 0, self.x.size - 2)
        t = (flat - self.x[i])[:, None]
        c0, c1, c2, c3 = self._c0[i], self._c1[i], self._c2[i], self._c3[i]
        if nu == 0:
            out = c0 + t * (c1 + t * (c2 + t * c3))
        elif nu == 1:
            out = c1 + t * (2.0 * c2 + 3.0 * t * c3)
        elif nu == 2:
            out = 2.0 * c2 + 6.0 * t * c3
        else:
            raise ValueError(f"derivative order must be 0, 1 or 2 (got {nu})")
        return np.asarray(out.reshape((*s_arr.shape, out.shape[-1])), dtype=float)

"""The rational curve core shared by the Bezier and NURBS planners.

A rational B-spline is evaluated as a polynomial B-spline in homogeneous coordinates
(w x, w y, w) with scipy's ``BSpline`` and projected back; a Bezier curve of degree n is the
B-spline with the clamped knot vector [0]*(n+1) + [1]*(n+1).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import quad
from scipy.interpolate import BSpline

from harness.core.errors import FieldError

__all__ = [
    "RationalCurve",
    "bezier_knots",
    "check_weights",
    "open_uniform_knots",
    "periodic_uniform_knots",
]

FloatArray = NDArray[np.float64]


def bezier_knots(degree: int) -> tuple[float, ...]:
    """The knot vector that makes a B-spline of ``degree`` a single Bezier segment on [0, 1]."""
    return (0.0,) * (degree + 1) + (1.0,) * (degree + 1)


def open_uniform_knots(n_points: int, order: int) -> tuple[float, ...]:
    """Open (clamped) uniform knot vector, e.g. [0 0 0 1 2 3 3 3] for 5 points, order 3."""
    spans = n_points - order + 1
    return (0.0,) * order + tuple(float(i) for i in range(1, spans)) + (float(spans),) * order


def periodic_uniform_knots(n_points: int, order: int) -> tuple[float, ...]:
    """Periodic (unclamped) uniform knot vector 0, 1, ..., n_points + order - 1."""
    return tuple(float(i) for i in range(n_points + order))


def check_weights(weights: tuple[float, ...], n_points: int) -> None:
    """Reject weights of the wrong count, negative weights and all-zero weights.

    Raises:
        FieldError: on field ``weights``.
    """
    if len(weights) != n_points:
        raise FieldError(
            "weights", f"needs one weight per control point ({n_points})", list(weights)
        )
    if any(w < 0.0 for w in weights):
        raise FieldError("weights", "must not be negative", list(weights))
    if not any(w > 0.0 for w in weights):
        raise FieldError("weights", "must not all be zero", list(weights))


def _check_knots(knots: tuple[float, ...], n_points: int, degree: int) -> None:
    order = degree + 1
    if len(knots) != n_points + order:
        raise FieldError(
            "knot_vector",
            f"needs {n_points} control points + order {order} = {n_points + order} knots, "
            f"has {len(knots)}",
            list(knots),
        )
    diffs = np.diff(knots)
    if np.any(diffs < 0.0):
        i = int(np.flatnonzero(diffs < 0.0)[0])
        raise FieldError(
            "knot_vector",
            f"must not decrease (knot {i + 1} = {knots[i + 1]} after {knots[i]})",
            list(knots),
        )
    if not knots[degree] < knots[n_points]:
        raise FieldError(
            "knot_vector",
            f"the curve's domain [t_{degree}, t_{n_points}] = [{knots[degree]}, "
            f"{knots[n_points]}] is empty",
            list(knots),
        )
    lo, hi = knots[degree], knots[n_points]
    interior = [k for k in knots if lo < k < hi]
    for k in set(interior):
        if interior.count(k) > degree:
            raise FieldError(
                "knot_vector",
                f"interior knot {k} repeats {interior.count(k)} times; more than the degree "
                f"{degree} breaks the curve apart",
                list(knots),
            )


@dataclass(frozen=True)
class RationalCurve:
    """A rational B-spline (NURBS) curve in the plane.

    Attributes:
        control_points: shape (n, 2) [cm].
        weights: shape (n,), non-negative, not all zero.
        degree: polynomial degree p (the paper's order k = p + 1).
        knots: non-decreasing knot vector of length n + p + 1.
    """

    control_points: FloatArray
    weights: FloatArray
    degree: int
    knots: FloatArray

    def __post_init__(self) -> None:
        pts = np.asarray(self.control_points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise FieldError("control_points", "must have shape (n, 2)", pts.shape)
        n = pts.shape[0]
        if self.degree < 1:
            raise FieldError("degree", "must be at least 1", self.degree)
        if n < self.degree + 1:
            raise FieldError(
                "degree",
                f"degree {self.degree} needs at least {self.degree + 1} control points, "
                f"there are {n}",
                self.degree,
            )
        w = tuple(float(v) for v in np.asarray(self.weights, dtype=float))
        check_weights(w, n)
        k = tuple(float(v) for v in np.asarray(self.knots, dtype=float))
        _check_knots(k, n, self.degree)
        object.__setattr__(self, "control_points", pts)
        object.__setattr__(self, "weights", np.asarray(w))
        object.__setattr__(self, "knots", np.asarray(k))
        lo, hi = self.domain
        probe = np.unique(np.concatenate([np.linspace(lo, hi, 257), self.knots.clip(lo, hi)]))
        denom = self._homogeneous(probe)[:, 2]
        if np.any(denom <= 1e-12):
            u = float(probe[np.argmax(denom <= 1e-12)])
            raise FieldError(
                "weights",
                f"the curve is undefined at parameter {u:g}: every control point that acts "
                "there has weight 0",
                list(w),
            )

    @property
    def n_points(self) -> int:
        """Number of control points."""
        return int(self.control_points.shape[0])

    @property
    def domain(self) -> tuple[float, float]:
        """Parameter interval [t_p, t_n] on which the curve is defined."""
        return float(self.knots[self.degree]), float(self.knots[self.n_points])

    @cached_property
    def _spline(self) -> BSpline:
        h = np.column_stack([self.control_points * self.weights[:, None], self.weights])
        return BSpline(self.knots, h, self.degree, extrapolate=False)

    @cached_property
    def _dspline(self) -> BSpline:
        return self._spline.derivative()

    def _homogeneous(self, u: FloatArray) -> FloatArray:
        lo, hi = self.domain
        return np.asarray(self._spline(np.clip(u, lo, hi)))

    def evaluate(self, u: FloatArray) -> FloatArray:
        """Points on the curve at parameters ``u`` of shape (N,), clipped to the domain.

        Returns:
            Shape (N, 2) [cm].
        """
        h = self._homogeneous(np.asarray(u, dtype=float))
        return h[:, :2] / h[:, 2:3]

    def derivative(self, u: FloatArray) -> FloatArray:
        """First derivative dC/du at ``u`` of shape (N,), (A' - C w') / w.

        Returns:
            Shape (N, 2) [cm per unit of u].
        """
        lo, hi = self.domain
        u = np.clip(np.asarray(u, dtype=float), lo, hi)
        h = np.asarray(self._spline(u))
        dh = np.asarray(self._dspline(u))
        c = h[:, :2] / h[:, 2:3]
        return (dh[:, :2] - c * dh[:, 2:3]) / h[:, 2:3]

    def basis(self, u: FloatArray) -> FloatArray:
        """Rational basis functions R_i(u) (paper Eq. 14 and 17), shape (N, n); rows sum to 1."""
        lo, hi = self.domain
        u = np.clip(np.asarray(u, dtype=float), lo, hi)
        n = self.n_points
        nb = np.asarray(BSpline(self.knots, np.eye(n), self.degree, extrapolate=False)(u))
        wn = nb * self.weights
        return wn / wn.sum(axis=1, keepdims=True)

    def arc_length(self) -> float:
        """True arc length [cm]: |C'(u)| integrated span by span with adaptive quadrature."""
        lo, hi = self.domain
        breaks = np.unique(self.knots[(self.knots >= lo) & (self.knots <= hi)])

        def speed(u: float) -> float:
            return float(np.linalg.norm(self.derivative(np.array([u]))[0]))

        total = 0.0
        for a, b in itertools.pairwise(breaks):
            # Open spans so that a derivative jump at a repeated knot is never straddled.
            value, _ = quad(speed, a, b, epsabs=1e-11, epsrel=1e-11, limit=200)
            total += value
        return total

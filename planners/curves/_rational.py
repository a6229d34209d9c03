"""The rational curve core shared by the Bezier and NURBS planners.

A rational B-spline is evaluated as a polynomial B-spline in homogeneous coordinates
(w x, w y, w), from its Cox-de Boor basis on each knot span, and projected back; a Bezier
curve of degree n is the B-spline with the clamped knot vector [0]*(n+1) + [1]*(n+1). The
arc length is adaptive Gauss-Legendre quadrature, span by span. Only numpy is used, so that
a curve planner starts quickly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np
from numpy.typing import NDArray

from harness.core.errors import FieldError

__all__ = [
    "RationalCurve",
    "bezier_knots",
    "check_weights",
    "open_uniform_knots",
    "periodic_uniform_knots",
]

FloatArray = NDArray[np.float64]

# The arc length's quadrature: Gauss-Legendre nodes per piece; a piece is halved until the
# rule on it and on its two halves agree to ARC_RTOL (or ARC_FLOOR of the whole length, for
# pieces where the curve barely moves), at most ARC_MAX_HALVINGS times and while fewer than
# ARC_MAX_PIECES pieces are left.
ARC_NODES = 10
ARC_RTOL = 1e-11
ARC_FLOOR = 1e-15
ARC_MAX_HALVINGS = 40
ARC_MAX_PIECES = 4096
# Parameters evaluated at once: the recursion's temporaries, 2p rows of this many values,
# then stay small enough to be reused from the allocator's pool and the cache.
BLOCK = 1024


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


def _span_basis(
    knots: FloatArray, degree: int, n_coefs: int, u: FloatArray
) -> tuple[int | NDArray[np.intp], FloatArray, FloatArray]:
    """The B-spline basis functions of ``degree`` that can be non-zero at parameters ``u`` (N,).

    ``u`` must lie in the domain [t_p, t_n] (n = ``n_coefs``). Each u is placed on the span
    t_i <= u < t_{i+1}, and u = t_n on the last span i = n - 1; the values come from the
    Cox-de Boor recursion (paper Eq. 18) one degree at a time, vectorised over u.

    Returns:
        (first, values, lower): i - p, one int when every u is on the same span, else shape
        (N,); N_{i-p}(u) .. N_i(u) of degree p, shape (p + 1, N); and N_{i-p+1}(u) .. N_i(u)
        of degree p - 1, shape (p, N), from which the derivative is built. On an empty last
        span (t_{n-1} = t_n) every value is 0, as Eq. (18) gives with 0/0 = 0.
    """
    rows = np.arange(1 - degree, degree + 1)[:, None]
    live = np.ones_like(u)
    span: int | NDArray[np.intp] = degree
    if n_coefs > degree + 1:
        span = degree + np.searchsorted(knots[degree + 1 : n_coefs], u, side="right")
        if knots[n_coefs - 1] == knots[n_coefs]:
            # Only u = t_n lands on the empty span: compute on the last real one, then zero.
            empty = span == n_coefs - 1
            live[empty] = 0.0
            span[empty] = np.searchsorted(knots, knots[n_coefs], side="left") - 1
        if span.size and span.min() == span.max():
            span = int(span[0])
    # Row m holds t_{i+m-p+1}, m = 0 .. 2p - 1: the knots that the recursion reads.
    t = knots[span + rows]
    right = t - u
    left = u - t
    values = live[None, :]
    for j in range(1, degree + 1):
        lower = values
        # Row r: N_{i-j+1+r} of degree j - 1 over t_{i+r+1} - t_{i+r+1-j}, never 0 on a span.
        temp = values / (t[degree : degree + j] - t[degree - j : degree])
        values = np.empty((j + 1, u.shape[0]))
        values[:j] = right[degree : degree + j] * temp
        values[j] = 0.0
        values[1:] += left[degree - j : degree] * temp
    return span - degree, values, lower


def _combine(first: int | NDArray[np.intp], values: FloatArray, coefs: FloatArray) -> FloatArray:
    """sum_a values[a] coefs[first + a]: a B-spline from its basis values (m, N) and
    coefficients (n, d), shape (N, d)."""
    if isinstance(first, int):
        return values.T @ coefs[first : first + values.shape[0]]
    return _scatter(first, values, coefs.shape[0]) @ coefs


def _scatter(first: int | NDArray[np.intp], values: FloatArray, n_coefs: int) -> FloatArray:
    """The full basis matrix (N, n) whose row k holds values[:, k] from column first[k] on."""
    m, n_u = values.shape
    out = np.zeros((n_u, n_coefs))
    if isinstance(first, int):
        out[:, first : first + m] = values.T
    else:
        cols = first + np.arange(m)[:, None]
        out.reshape(-1)[cols + np.arange(n_u) * n_coefs] = values
    return out


def _blockwise(fn: Callable[[FloatArray], FloatArray], u: FloatArray) -> FloatArray:
    """``fn`` applied to ``u`` (N,) in blocks of at most BLOCK, its rows concatenated."""
    if u.shape[0] <= BLOCK:
        return fn(u)
    return np.concatenate([fn(u[i : i + BLOCK]) for i in range(0, u.shape[0], BLOCK)])


@cache
def _gauss_legendre() -> tuple[FloatArray, FloatArray]:
    """Nodes on [-1, 1] and weights of the ARC_NODES-point Gauss-Legendre rule."""
    x, w = np.polynomial.legendre.leggauss(ARC_NODES)
    return np.asarray(x, dtype=float), np.asarray(w, dtype=float)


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
    def _coefs(self) -> FloatArray:
        """Homogeneous control points (w x, w y, w), shape (n, 3)."""
        return np.column_stack([self.control_points * self.weights[:, None], self.weights])

    @cached_property
    def _dcoefs(self) -> FloatArray:
        """Control points of the homogeneous curve's derivative, the B-spline of degree p - 1
        on the knots t_1 .. t_{n+p-1}: p (H_{i+1} - H_i) / (t_{i+p+1} - t_{i+1}), shape
        (n - 1, 3).

        A zero knot difference belongs to a basis function that is zero everywhere, so its
        point is set to 0.
        """
        p, n = self.degree, self.n_points
        dt = (self.knots[p + 1 : n + p] - self.knots[1:n])[:, None]
        diff = p * np.diff(self._coefs, axis=0)
        return np.divide(diff, dt, out=np.zeros_like(diff), where=dt != 0.0)

    def _homogeneous(self, u: FloatArray) -> FloatArray:
        lo, hi = self.domain
        return _blockwise(self._homogeneous_block, np.clip(u, lo, hi))

    def _homogeneous_block(self, u: FloatArray) -> FloatArray:
        first, values, _ = _span_basis(self.knots, self.degree, self.n_points, u)
        return _combine(first, values, self._coefs)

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
        return _blockwise(self._derivative_block, np.clip(np.asarray(u, dtype=float), lo, hi))

    def _derivative_block(self, u: FloatArray) -> FloatArray:
        first, values, lower = _span_basis(self.knots, self.degree, self.n_points, u)
        h = _combine(first, values, self._coefs)
        # N_{j+1} of degree p - 1 on t is N_j on the derivative's knots t_1 .. t_{n+p-1}.
        dh = _combine(first, lower, self._dcoefs)
        c = h[:, :2] / h[:, 2:3]
        return (dh[:, :2] - c * dh[:, 2:3]) / h[:, 2:3]

    def basis(self, u: FloatArray) -> FloatArray:
        """Rational basis functions R_i(u) (paper Eq. 14 and 17), shape (N, n); rows sum to 1."""
        lo, hi = self.domain
        return _blockwise(self._basis_block, np.clip(np.asarray(u, dtype=float), lo, hi))

    def _basis_block(self, u: FloatArray) -> FloatArray:
        first, values, _ = _span_basis(self.knots, self.degree, self.n_points, u)
        wn = _scatter(first, values, self.n_points) * self.weights
        return wn / wn.sum(axis=1, keepdims=True)

    def arc_length(self) -> float:
        """True arc length [cm]: |C'(u)| integrated span by span with adaptive quadrature."""
        lo, hi = self.domain
        breaks = np.unique(self.knots[(self.knots >= lo) & (self.knots <= hi)])
        # Gauss nodes lie inside their piece, so a derivative jump at a knot is never straddled.
        a, b = breaks[:-1], breaks[1:]
        coarse = self._gauss_lengths(a, b)
        floor = ARC_FLOOR * float(coarse.sum())
        done: list[float] = []
        for halving in range(ARC_MAX_HALVINGS):
            mid = 0.5 * (a + b)
            halves = self._gauss_lengths(np.concatenate([a, mid]), np.concatenate([mid, b]))
            left, right = halves[: a.size], halves[a.size :]
            fine = left + right
            ok = np.abs(fine - coarse) <= np.maximum(ARC_RTOL * np.abs(fine), floor)
            # A speed that is not finite never settles: its piece is kept, and so is the
            # rest when the caps are reached, rather than halved without end.
            ok |= ~np.isfinite(fine)
            if halving == ARC_MAX_HALVINGS - 1 or 2 * np.count_nonzero(~ok) > ARC_MAX_PIECES:
                ok[:] = True
            done.extend(fine[ok].tolist())
            if ok.all():
                break
            keep = ~ok
            a = np.concatenate([a[keep], mid[keep]])
            b = np.concatenate([mid[keep], b[keep]])
            coarse = np.concatenate([left[keep], right[keep]])
        return math.fsum(done)

    def _gauss_lengths(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Gauss-Legendre estimate of the arc length [cm] over each piece [a_j, b_j], shape (M,)."""
        x, w = _gauss_legendre()
        half = 0.5 * (b - a)
        u = ((a + b)[:, None] * 0.5 + half[:, None] * x).ravel()
        speed = np.linalg.norm(self.derivative(u), axis=1).reshape(a.size, x.size)
        return np.asarray(half * (speed @ w))

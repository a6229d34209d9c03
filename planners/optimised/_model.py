"""The optimised curve as a function of its free parameters, with analytic derivatives.

A curve of a fixed layout (degree, knot vector, number of control points) is described by a
parameter vector ``theta``: the interior control points (x, y) [cm], then the interior
weights. The first and last control points are the scenario's start and goal, and their
weights are 1 (a rational curve is unchanged when every weight is scaled, so fixing one
removes that freedom). Points, first derivatives and their derivatives with respect to
``theta`` are evaluated from basis matrices computed once per set of curve parameters.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from planners.curves import RationalCurve, bezier_knots, open_uniform_knots

__all__ = ["CurveJets", "CurveModel", "Quadrature"]

FloatArray = NDArray[np.float64]
GAUSS_NODES = 8
FIT_SAMPLES_PER_POINT = 20


@dataclass(frozen=True)
class CurveJets:
    """Curve values and their sensitivities at K curve parameters.

    Attributes:
        point: C(u), shape (K, 2) [cm].
        tangent: C'(u), shape (K, 2) [cm per unit of u].
        d_point: dC/dtheta, shape (K, 2, D).
        d_tangent: dC'/dtheta, shape (K, 2, D).
    """

    point: FloatArray
    tangent: FloatArray
    d_point: FloatArray
    d_tangent: FloatArray


@dataclass(frozen=True)
class Quadrature:
    """Gauss-Legendre nodes on each knot span, for the arc length.

    Attributes:
        u: nodes, shape (G,).
        weights: quadrature weights (span widths included), shape (G,).
    """

    u: FloatArray
    weights: FloatArray


def _gauss(knots: FloatArray, degree: int, n_points: int, pieces: int) -> Quadrature:
    x, w = np.polynomial.legendre.leggauss(GAUSS_NODES)
    breaks = np.unique(knots[degree : n_points + 1])
    us, ws = [], []
    for a, b in itertools.pairwise(breaks):
        edges = np.linspace(a, b, pieces + 1)
        for lo, hi in itertools.pairwise(edges):
            half = 0.5 * (hi - lo)
            us.append(lo + half * (x + 1.0))
            ws.append(half * w)
    return Quadrature(np.concatenate(us), np.concatenate(ws))


def _rational(
    nb: FloatArray, dnb: FloatArray, points: FloatArray, weights: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """W, W', C and C' at K parameters, from the basis N (K, n), its derivative N' (K, n),
    the control points (n, 2) [cm] and the weights (n,).

    With A = sum N_i w_i P_i and W = sum N_i w_i: C = A / W [cm] and C' = (A' - C W') / W
    [cm per unit of u], each shape (K, 2); W and W' have shape (K,).
    """
    big_w = nb @ weights
    d_big_w = dnb @ weights
    c = (nb @ (weights[:, None] * points)) / big_w[:, None]
    dc = ((dnb @ (weights[:, None] * points)) - c * d_big_w[:, None]) / big_w[:, None]
    return big_w, d_big_w, c, dc


@dataclass(frozen=True)
class CurveModel:
    """A rational B-spline layout with fixed end points, parameterised for optimisation.

    Attributes:
        start: the first control point, the scenario's start (x, y) [cm].
        goal: the last control point, the scenario's goal (x, y) [cm].
        degree: polynomial degree p.
        knots: clamped knot vector of length n + p + 1.
        n_points: number of control points n (>= p + 1, >= 3).
    """

    start: tuple[float, float]
    goal: tuple[float, float]
    degree: int
    knots: FloatArray
    n_points: int

    @classmethod
    def bezier(
        cls, start: tuple[float, float], goal: tuple[float, float], degree: int
    ) -> CurveModel:
        """A single rational Bezier segment of ``degree`` (degree + 1 control points)."""
        return cls(start, goal, degree, np.array(bezier_knots(degree)), degree + 1)

    @classmethod
    def nurbs(
        cls, start: tuple[float, float], goal: tuple[float, float], order: int, n_points: int
    ) -> CurveModel:
        """A NURBS of ``order`` (degree + 1) over ``n_points`` with an open uniform knot vector."""
        knots = np.array(open_uniform_knots(n_points, order))
        return cls(start, goal, order - 1, knots, n_points)

    @property
    def n_free_points(self) -> int:
        """Number of interior (optimised) control points."""
        return self.n_points - 2

    @property
    def n_params(self) -> int:
        """Length D of ``theta``: two coordinates and one weight per interior point."""
        return 3 * self.n_free_points

    @property
    def domain(self) -> tuple[float, float]:
        """Parameter interval [t_p, t_n] of the curve."""
        return float(self.knots[self.degree]), float(self.knots[self.n_points])

    def unpack(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Control points (n, 2) [cm] and weights (n,) from ``theta`` (D,)."""
        theta = np.asarray(theta, dtype=float)
        m = self.n_free_points
        points = np.empty((self.n_points, 2))
        points[0], points[-1] = self.start, self.goal
        points[1:-1] = theta[: 2 * m].reshape(m, 2)
        weights = np.ones(self.n_points)
        weights[1:-1] = theta[2 * m :]
        return points, weights

    def pack(self, points: FloatArray, weights: FloatArray) -> FloatArray:
        """``theta`` (D,) from all n control points [cm] and weights (end weights must be 1)."""
        points = np.asarray(points, dtype=float)
        weights = np.asarray(weights, dtype=float)
        return np.concatenate([points[1:-1].ravel(), weights[1:-1] / weights[0]])

    def curve(self, theta: FloatArray) -> RationalCurve:
        """The :class:`RationalCurve` that ``theta`` describes."""
        points, weights = self.unpack(theta)
        return RationalCurve(points, weights, self.degree, self.knots)

    def basis(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """B-spline basis N_i(u) and its derivative N_i'(u), each shape (K, n)."""
        lo, hi = self.domain
        u = np.clip(np.asarray(u, dtype=float), lo, hi)
        spline = BSpline(self.knots, np.eye(self.n_points), self.degree, extrapolate=False)
        return np.asarray(spline(u)), np.asarray(spline.derivative()(u))

    @cached_property
    def quadrature(self) -> Quadrature:
        """Gauss nodes for the arc length: at least 32 pieces over the whole domain."""
        spans = len(np.unique(self.knots[self.degree : self.n_points + 1])) - 1
        return _gauss(self.knots, self.degree, self.n_points, max(2, -(-32 // spans)))

    def jets(self, theta: FloatArray, basis: tuple[FloatArray, FloatArray]) -> CurveJets:
        """Points, tangents and their derivatives with respect to ``theta``.

        With A = sum N_i w_i P_i and W = sum N_i w_i: C = A / W, C' = (A' - C W') / W,
        dC/dP_i = R_i, dC'/dP_i = R_i' for the rational basis R_i = N_i w_i / W, and
        dC/dw_i = N_i (P_i - C) / W, whose u-derivative is dC'/dw_i.

        Args:
            theta: parameters, shape (D,).
            basis: ``self.basis(u)`` for the K parameters wanted.
        """
        nb, dnb = basis
        points, weights = self.unpack(theta)
        big_w, d_big_w, c, dc = _rational(nb, dnb, points, weights)
        r = nb * weights / big_w[:, None]
        dr = (dnb * weights - r * d_big_w[:, None]) / big_w[:, None]
        k, m = nb.shape[0], self.n_free_points
        d_point = np.zeros((k, 2, 3 * m))
        d_tangent = np.zeros((k, 2, 3 * m))
        inner = slice(1, -1)
        # Coordinates: x of point j is theta[2j], y is theta[2j + 1].
        d_point[:, 0, 0 : 2 * m : 2] = r[:, inner]
        d_point[:, 1, 1 : 2 * m : 2] = r[:, inner]
        d_tangent[:, 0, 0 : 2 * m : 2] = dr[:, inner]
        d_tangent[:, 1, 1 : 2 * m : 2] = dr[:, inner]
        rel = points[None, inner, :] - c[:, None, :]  # (K, m, 2): P_i - C
        n_in, dn_in = nb[:, inner], dnb[:, inner]
        inv_w = 1.0 / big_w[:, None, None]
        dcw = n_in[:, :, None] * rel * inv_w
        ddcw = (dn_in[:, :, None] * rel - n_in[:, :, None] * dc[:, None, :]) * inv_w - dcw * (
            d_big_w[:, None, None] * inv_w
        )
        d_point[:, :, 2 * m :] = dcw.transpose(0, 2, 1)
        d_tangent[:, :, 2 * m :] = ddcw.transpose(0, 2, 1)
        return CurveJets(c, dc, d_point, d_tangent)

    def length_and_gradient(
        self, theta: FloatArray, basis: tuple[FloatArray, FloatArray]
    ) -> tuple[float, FloatArray]:
        """Arc length [cm] by Gauss quadrature and its gradient (D,) [cm per unit of theta].

        The gradient is sum_k g_k t_k . dC'_k/dtheta over the nodes, with g_k the quadrature
        weights and t_k the unit tangents; the sums over nodes are matrix products with the
        basis, so dC'/dtheta (K, 2, D) is never formed.

        Args:
            theta: parameters, shape (D,).
            basis: ``self.basis(self.quadrature.u)``.
        """
        nb, dnb = basis
        points, weights = self.unpack(theta)
        big_w, d_big_w, c, dc = _rational(nb, dnb, points, weights)
        speed = np.sqrt(np.einsum("ki,ki->k", dc, dc))
        a = (self.quadrature.weights / np.maximum(speed, 1e-12))[:, None] * dc / big_w[:, None]
        # Points: dC'/dP_j = R_j' = (N_j' w_j - R_j W') / W with R_j = N_j w_j / W.
        a_dw = a * (d_big_w / big_w)[:, None]
        g_points = weights[:, None] * (dnb.T @ a - nb.T @ a_dw)
        # Weights: dC'/dw_j = (N_j' (P_j - C) - N_j C') / W - N_j (P_j - C) W' / W^2.
        a_c, adw_c = np.einsum("ki,ki->k", a, c), np.einsum("ki,ki->k", a_dw, c)
        a_dc = np.einsum("ki,ki->k", a, dc)
        g_weights = (
            np.einsum("ji,ji->j", points, dnb.T @ a)
            - dnb.T @ a_c
            - nb.T @ a_dc
            - np.einsum("ji,ji->j", points, nb.T @ a_dw)
            + nb.T @ adw_c
        )
        grad = np.concatenate([g_points[1:-1].ravel(), g_weights[1:-1]])
        return float(self.quadrature.weights @ speed), grad

    def points(self, theta: FloatArray, nb: FloatArray) -> FloatArray:
        """Curve points (K, 2) [cm] from the basis ``nb`` (K, n) of :meth:`basis`."""
        points, weights = self.unpack(theta)
        return (nb @ (weights[:, None] * points)) / (nb @ weights)[:, None]

    def length(self, theta: FloatArray, basis: tuple[FloatArray, FloatArray]) -> float:
        """Arc length [cm] by Gauss quadrature, without the gradient (for metaheuristics)."""
        _, _, _, dc = _rational(*basis, *self.unpack(theta))
        return float(self.quadrature.weights @ np.linalg.norm(dc, axis=1))

    def fit(self, xy: FloatArray) -> FloatArray:
        """Least-squares fit of the control points to a path, weights 1, ends fixed.

        The path's samples are placed at parameters proportional to their arc length along
        it; the interior control points then solve a linear least-squares problem.

        Args:
            xy: path from the start to the goal, shape (N, 2) [cm], N >= 2.

        Returns:
            ``theta`` (D,) of the fitted curve.
        """
        xy = np.asarray(xy, dtype=float)
        seg = np.hypot(*np.diff(xy, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        # Resample uniformly along the path, so a polyline of few vertices still pins
        # every control point and each stretch counts by its length.
        s_fit = np.linspace(0.0, s[-1], FIT_SAMPLES_PER_POINT * self.n_points)
        xy = np.column_stack([np.interp(s_fit, s, xy[:, 0]), np.interp(s_fit, s, xy[:, 1])])
        lo, hi = self.domain
        u = lo + (hi - lo) * s_fit / s[-1]
        nb, _ = self.basis(u)
        rhs = xy - np.outer(nb[:, 0], self.start) - np.outer(nb[:, -1], self.goal)
        inner, *_ = np.linalg.lstsq(nb[:, 1:-1], rhs, rcond=None)
        points = np.vstack([self.start, inner, self.goal])
        return self.pack(points, np.ones(self.n_points))

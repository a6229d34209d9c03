"""Clearance of the arm along a tip curve: smooth constraints with gradients, and a certificate.

The constraints are evaluated at samples of the curve, with their analytic gradient with
respect to the tip position (through the inverse kinematics). The certificate covers every
point of the curve, between the samples too: on a parameter interval of width h around u_m
the tip stays within rho = L h / 2 of C(u_m), where L bounds |C'| on a piece of a knot span
(from the Bernstein coefficients of the homogeneous curve and of its derivative on that
piece, see :func:`tangent_bounds`). For tip positions in that disc, which must lie inside
the annulus where theta2 is neither 0 nor pi, no point of either link moves more than
rho / min|sin theta2| (the elbow moves |dx| / |sin theta2| for a tip step dx, and a point of
link 2 interpolates the elbow and the tip), and the joint angles move at most
rho / (l1 min|sin theta2|) and rho R / (l1 l2 min|sin theta2|); so the clearance and the
joint-limit margins at C(u_m) less those moves are lower bounds over the whole interval.
Intervals whose bound is too small are halved until it holds or a curve point fails.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from harness.core.collision import clearance
from harness.core.geometry import Circle, Obstacle
from harness.core.kinematics import Arm, inverse_kinematics
from planners.optimised._model import CurveModel

__all__ = [
    "CurveCertificate",
    "TipConstraints",
    "certify_curve",
    "tangent_bounds",
    "tip_constraints",
]

FloatArray = NDArray[np.float64]
REACH_MARGIN_CM = 0.05  # keeps the tip off the outer rim, where theta2 = 0 is singular
MAX_INTERVALS = 400_000
NUMERIC_STEP_CM = 1e-6


@dataclass(frozen=True)
class TipConstraints:
    """Constraint values at K tip positions, each >= 0 when satisfied, with their gradients.

    Columns: one per obstacle (clearance of the nearer link minus the required clearance
    [cm]), then the four joint-limit margins (theta1 - lower, upper - theta1, theta2 - lower,
    upper - theta2) scaled by l1 to cm, then the reach margin [cm].

    Attributes:
        values: shape (K, G).
        gradient: d values / d tip, shape (K, G, 2).
    """

    values: FloatArray
    gradient: FloatArray


def _circles_link(
    centers: FloatArray, a: FloatArray, b: FloatArray, *, unit: bool = True
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Distances from circle centres (M, 2) to segments ab (K, 2), each (K, M) [cm].

    Returns:
        (d, t, n): the distances, the closest point's position t in [0, 1] along each
        segment, and the unit vectors from the centres to the closest points (K, M, 2),
        empty unless ``unit``.
    """
    ax, ay = a[:, 0:1], a[:, 1:2]
    abx, aby = b[:, 0:1] - ax, b[:, 1:2] - ay
    rx, ry = centers[:, 0] - ax, centers[:, 1] - ay  # (K, M)
    denom = np.maximum(abx * abx + aby * aby, 1e-300)
    t = np.clip((rx * abx + ry * aby) / denom, 0.0, 1.0)
    vx, vy = t * abx - rx, t * aby - ry
    d = np.sqrt(vx * vx + vy * vy)
    if not unit:
        return d, t, np.zeros((0, 0, 2))
    inv = 1.0 / np.maximum(d, 1e-12)
    return d, t, np.stack([vx * inv, vy * inv], axis=-1)


def _other_clearance(arm: Arm, obstacles: Sequence[Obstacle], xy: FloatArray) -> FloatArray:
    return clearance(arm, obstacles, inverse_kinematics(arm, xy, check=False))


def tip_constraints(
    arm: Arm,
    obstacles: Sequence[Obstacle],
    xy: FloatArray,
    required_cm: float,
    *,
    gradient: bool = True,
) -> TipConstraints:
    """The constraints of :class:`TipConstraints` at tip positions ``xy`` (K, 2) [cm].

    Discs are handled in closed form; the gradient of a link's distance to a disc follows
    from the envelope theorem (the closest point moves with the link: d/da = (1 - t) n,
    d/db = t n for the closest point a + t (b - a)). Other obstacle shapes use the same
    clearance as the harness, differentiated numerically in the tip plane.

    Args:
        arm: the arm (its IK branch, limits and link radius are used).
        obstacles: the M obstacles.
        xy: tip positions, shape (K, 2) [cm].
        required_cm: clearance each link must keep from each obstacle [cm].
        gradient: compute the gradient (else it is an empty array).
    """
    xy = np.asarray(xy, dtype=float)
    k = xy.shape[0]
    l1, l2 = arm.link_lengths
    q = inverse_kinematics(arm, xy, check=False)
    t1 = q[:, 0]
    elbow = l1 * np.stack([np.cos(t1), np.sin(t1)], axis=1)
    discs = [i for i, o in enumerate(obstacles) if isinstance(o, Circle)]
    others = [i for i, o in enumerate(obstacles) if not isinstance(o, Circle)]
    m = len(obstacles)
    values = np.empty((k, m + 5))
    if discs:
        centers = np.array([obstacles[i].center for i in discs])  # type: ignore[attr-defined]
        radii = np.array([obstacles[i].radius for i in discs])  # type: ignore[attr-defined]
        d1, t_1, n1 = _circles_link(centers, np.zeros_like(elbow), elbow, unit=gradient)
        d2, t_2, n2 = _circles_link(centers, elbow, xy, unit=gradient)
        first = d1 < d2
        values[:, discs] = np.where(first, d1, d2) - radii - arm.link_radius - required_cm
    if others:
        values[:, others] = _other_clearance(arm, [obstacles[i] for i in others], xy) - (
            required_cm
        )
    (lo1, hi1), (lo2, hi2) = arm.shoulder_limits, arm.elbow_limits
    values[:, m] = l1 * (q[:, 0] - lo1)
    values[:, m + 1] = l1 * (hi1 - q[:, 0])
    values[:, m + 2] = l1 * (q[:, 1] - lo2)
    values[:, m + 3] = l1 * (hi2 - q[:, 1])
    outer = arm.reach - REACH_MARGIN_CM
    values[:, m + 4] = (outer**2 - np.einsum("ki,ki->k", xy, xy)) / (2.0 * outer)
    if not gradient:
        return TipConstraints(values, np.zeros((0, 0, 2)))
    t12 = q[:, 0] + q[:, 1]
    s2 = np.sin(q[:, 1])
    s2 = np.where(np.abs(s2) < 1e-9, np.copysign(1e-9, s2 + 0.0), s2)
    # Rows of the inverse Jacobian: dtheta1/dx = (cos t12, sin t12) / (l1 sin t2),
    # dtheta2/dx = -x / (l1 l2 sin t2); the elbow moves by l1 (-sin t1, cos t1) dtheta1.
    dq1 = np.stack([np.cos(t12), np.sin(t12)], axis=1) / (l1 * s2[:, None])
    dq2 = -xy / (l1 * l2 * s2[:, None])
    elbow_jac = l1 * np.einsum("ki,kj->kij", np.stack([-np.sin(t1), np.cos(t1)], axis=1), dq1)
    grad = np.empty((k, m + 5, 2))
    if discs:
        g1 = np.einsum("km,kmi,kij->kmj", t_1, n1, elbow_jac)
        g2 = np.einsum("km,kmi,kij->kmj", 1.0 - t_2, n2, elbow_jac) + t_2[..., None] * n2
        grad[:, discs] = np.where(first[..., None], g1, g2)
    for i in others:
        for axis in range(2):
            step = np.zeros(2)
            step[axis] = NUMERIC_STEP_CM
            hi = _other_clearance(arm, [obstacles[i]], xy + step)[:, 0]
            lo = _other_clearance(arm, [obstacles[i]], xy - step)[:, 0]
            grad[:, i, axis] = (hi - lo) / (2.0 * NUMERIC_STEP_CM)
    grad[:, m] = l1 * dq1
    grad[:, m + 1] = -l1 * dq1
    grad[:, m + 2] = l1 * dq2
    grad[:, m + 3] = -l1 * dq2
    grad[:, m + 4] = -xy / outer
    return TipConstraints(values, grad)


def tangent_bounds(
    model: CurveModel, theta: FloatArray, *, pieces: int = 32
) -> tuple[FloatArray, FloatArray]:
    """An upper bound of |C'(u)| on each of about ``pieces`` parameter pieces.

    Each knot span is cut into equal pieces; on a piece the homogeneous curve
    h = (A, W) = (sum N_i w_i P_i, sum N_i w_i) is one polynomial of degree p, whose
    Bernstein coefficients b_j follow from its values at p + 1 nodes. With c the mean of the
    projected coefficients, C' = (A' - c W' - (C - c) W') / W, and by the convex hull
    property of the Bernstein form (all b_j's weights are positive): |A' - c W'| and |W'| are
    at most p / du times the largest coefficient difference, |C - c| at most the farthest
    projected coefficient, and W at least the smallest weight coefficient.

    Returns:
        (edges, bound): piece edges, shape (S + 1,), and the bound on each piece, shape (S,)
        [cm per unit of u].
    """
    points, weights = model.unpack(theta)
    p, t, n = model.degree, model.knots, model.n_points
    breaks = np.unique(t[p : n + 1])
    per_span = max(1, -(-pieces // (breaks.size - 1)))
    edges = np.unique(
        np.concatenate([np.linspace(a, b, per_span + 1) for a, b in itertools.pairwise(breaks)])
    )
    lo, hi = edges[:-1], edges[1:]
    # Nodes slightly inside each piece's ends pick that piece's polynomial at a knot.
    tau = np.linspace(0.0, 1.0, p + 1)
    inner = np.clip(tau, 1e-12, 1.0 - 1e-12)
    u = lo[:, None] + (hi - lo)[:, None] * inner
    nb, _ = model.basis(u.ravel())
    hom = nb @ np.column_stack([weights[:, None] * points, weights])  # (S * (p + 1), 3)
    values = hom.reshape(lo.size, p + 1, 3)
    # Values were taken at the clipped nodes: fit the Bernstein form at those nodes.
    coef = np.einsum("ij,sjk->sik", _bernstein_inverse_at(p, inner), values)
    w_coef = coef[:, :, 2]
    proj = coef[:, :, :2] / w_coef[:, :, None]
    c = proj.mean(axis=1, keepdims=True)
    shifted = coef[:, :, :2] - c * w_coef[:, :, None]
    scale = p / (hi - lo)
    d_a = np.linalg.norm(np.diff(shifted, axis=1), axis=2).max(axis=1) * scale
    d_w = np.abs(np.diff(w_coef, axis=1)).max(axis=1) * scale
    far = np.linalg.norm(proj - c, axis=2).max(axis=1)
    w_min = w_coef.min(axis=1)
    bound = np.where(w_min > 0.0, (d_a + far * d_w) / np.maximum(w_min, 1e-300), np.inf)
    return edges, bound


def _bernstein_inverse_at(degree: int, nodes: FloatArray) -> FloatArray:
    i = np.arange(degree + 1)
    binom = np.array([math.comb(degree, j) for j in i], dtype=float)
    colloc = binom * nodes[:, None] ** i * (1.0 - nodes[:, None]) ** (degree - i)
    return np.array(np.linalg.inv(colloc), dtype=np.float64)


@dataclass(frozen=True)
class CurveCertificate:
    """What :func:`certify_curve` proves about the arm along the whole curve.

    Attributes:
        ok: every point of the curve is reachable within the joint limits with at least the
            required clearance.
        lower_bound_cm: a lower bound of the clearance over the certified intervals, or the
            clearance found at the failing sample [cm].
        intervals: number of parameter intervals in the final subdivision.
        failed_at: curve parameter of the first failure, NaN when ``ok``.
        reason: "" when ``ok``, else what failed.
    """

    ok: bool
    lower_bound_cm: float
    intervals: int
    failed_at: float
    reason: str


def _sin_theta2(arm: Arm, r: FloatArray) -> FloatArray:
    l1, l2 = arm.link_lengths
    c = np.clip((r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    return np.sqrt(1.0 - c * c)


def certify_curve(
    model: CurveModel,
    theta: FloatArray,
    arm: Arm,
    obstacles: Sequence[Obstacle],
    required_cm: float,
    *,
    initial_intervals: int = 8,
) -> CurveCertificate:
    """Prove (or refute) the required clearance at every point of the curve.

    Args:
        model: the curve layout.
        theta: its parameters, shape (D,).
        arm: the arm.
        obstacles: the obstacles.
        required_cm: clearance the arm must keep [cm].
        initial_intervals: intervals per piece of :func:`tangent_bounds` to start from.
    """
    curve = model.curve(theta)
    edges, bound = tangent_bounds(model, theta)
    l1, l2 = arm.link_lengths
    (lo1, hi1), (lo2, hi2) = arm.shoulder_limits, arm.elbow_limits
    lo = np.concatenate(
        [np.linspace(a, b, initial_intervals + 1)[:-1] for a, b in itertools.pairwise(edges)]
    )
    width = np.concatenate(
        [np.diff(np.linspace(a, b, initial_intervals + 1)) for a, b in itertools.pairwise(edges)]
    )
    lowest = math.inf
    total = 0
    while lo.size:
        mid = lo + 0.5 * width
        span = np.clip(np.searchsorted(edges, mid, side="right") - 1, 0, bound.size - 1)
        rho = bound[span] * 0.5 * width
        xy = curve.evaluate(mid)
        r = np.hypot(xy[:, 0], xy[:, 1])
        q = inverse_kinematics(arm, xy, check=False)
        c = (
            clearance(arm, obstacles, q).min(axis=1)
            if len(obstacles)
            else np.full(mid.size, np.inf)
        )
        margins = np.stack([q[:, 0] - lo1, hi1 - q[:, 0], q[:, 1] - lo2, hi2 - q[:, 1]], axis=1)
        bad = (
            (r > arm.reach)
            | (r < arm.inner_radius)
            | (c < required_cm)
            | (margins.min(axis=1) < 0.0)
        )
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            return CurveCertificate(
                False, float(c[i]), total + lo.size, float(mid[i]), "a curve point fails"
            )
        r_lo, r_hi = r - rho, r + rho
        inside = (r_hi < arm.reach) & (r_lo > arm.inner_radius)
        # atan2 jumps on the negative x axis: a disc across it is never certified.
        inside &= ~((xy[:, 0] - rho < 0.0) & (np.abs(xy[:, 1]) <= rho))
        s_min = np.minimum(_sin_theta2(arm, np.clip(r_lo, 0.0, None)), _sin_theta2(arm, r_hi))
        s_min = np.where(inside, s_min, 0.0)
        with np.errstate(divide="ignore"):
            move = np.where(s_min > 0.0, rho / s_min, np.inf)
            dq1 = move / l1
            dq2 = np.where(s_min > 0.0, rho * r_hi / (l1 * l2 * s_min), np.inf)
        c_lb = c - move
        ok = (
            (c_lb >= required_cm)
            & (margins[:, 0] >= dq1)
            & (margins[:, 1] >= dq1)
            & (margins[:, 2] >= dq2)
            & (margins[:, 3] >= dq2)
        )
        if np.any(ok):
            lowest = min(lowest, float(c_lb[ok].min()))
        total += int(np.count_nonzero(ok))
        lo, width = lo[~ok], width[~ok]
        if total + 2 * lo.size > MAX_INTERVALS:
            return CurveCertificate(
                False,
                lowest,
                total + lo.size,
                float(lo[0] + 0.5 * width[0]),
                "the bound did not close within the interval budget",
            )
        lo = np.concatenate([lo, lo + 0.5 * width])
        width = np.concatenate([0.5 * width, 0.5 * width])
    return CurveCertificate(True, lowest, total, math.nan, "")

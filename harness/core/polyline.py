"""Polylines: paths sampled as points of shape (N, 2), tip paths in cm or joint paths in rad.

One length and one curvature for every table that reports them (Table 3, the planner table,
the sweep), so that a column means the same thing wherever it appears.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Curvature", "discrete_curvature", "polyline_length", "simplify_polyline"]

#: Segments shorter than this are repeated points, dropped before the curvature [cm].
REPEATED_POINT_CM = 1e-12


def polyline_length(points: ArrayLike) -> float:
    """Length of the polyline through ``points`` of shape (N, 2), in the points' unit.

    Tip samples in cm give cm; joint samples (theta1, theta2) in rad give the Euclidean
    joint-space length in rad. Fewer than two points give 0.
    """
    p = np.asarray(points, dtype=float)
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


class Curvature(NamedTuple):
    """The discrete curvature of a tip polyline, summed up.

    Attributes:
        max_per_cm: its largest value [1/cm].
        squared_integral_per_cm: the integral of its square over arc length [1/cm].
    """

    max_per_cm: float
    squared_integral_per_cm: float


def discrete_curvature(xy: ArrayLike) -> Curvature:
    """Curvature of a sampled tip path of shape (N, 2) [cm]: its largest value and the
    integral of its square.

    At each interior vertex the curvature is the turning angle there (in [0, pi]) over the
    mean length of the two segments beside it, and that mean length is the vertex's share of
    the integral. A polyline corner therefore counts as one large value, as it should for a
    path the arm must stop at. Repeated points are dropped first.

    Returns:
        (largest curvature [1/cm], integral of curvature squared over length [1/cm]); both 0
        for a straight path or one of fewer than three distinct points.
    """
    d = np.diff(np.asarray(xy, dtype=float), axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    keep = seg > REPEATED_POINT_CM
    d, seg = d[keep], seg[keep]
    if len(seg) < 2:
        return Curvature(0.0, 0.0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = np.einsum("ij,ij->i", d[:-1], d[1:])
    turn = np.abs(np.arctan2(cross, dot))
    ds = 0.5 * (seg[:-1] + seg[1:])
    kappa = turn / ds
    return Curvature(float(kappa.max()), float(np.sum(kappa**2 * ds)))


def simplify_polyline(points: ArrayLike, tolerance: float) -> np.ndarray:
    """The vertices of ``points`` (N, 2) that keep every point within ``tolerance`` of the
    polyline through them (Ramer-Douglas-Peucker), first and last always kept; shape (M, 2).

    For storing a path to draw: a curve sampled at 1,001 points needs a few dozen vertices
    to stay within 0.01 cm. Distances are to the segments, in the points' unit.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2), got {p.shape}")
    if tolerance < 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    n = len(p)
    if n <= 2:
        return p.copy()
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b, inner = p[i], p[j], p[i + 1 : j]
        ab = b - a
        denom = float(ab @ ab)
        if denom == 0.0:
            d = np.hypot(*(inner - a).T)
        else:
            t = np.clip((inner - a) @ ab / denom, 0.0, 1.0)
            d = np.hypot(*(inner - (a + t[:, None] * ab)).T)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack += [(i, m), (m, j)]
    return p[keep]

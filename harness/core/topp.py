"""The machinery both time laws share: a discretised time-optimal path parameterisation (TOPP,
in the style of TOPP-RA) of a checked path under constraints linear in the path acceleration.

The path coordinate s is the tip's arc length [cm] and x = (ds/dt)^2 [cm^2/s^2]. At every path
sample a law states its constraints as rows ``A u + B x <= C`` in u = s'' [cm/s^2] and x, and
an upper bound ``x_max`` (speeds, and where the rows leave no u at all). A backward pass finds
the largest x at every sample from which the arm can still stop at the goal; a forward pass
from rest accelerates as hard as the rows and that bound allow. Between samples s'' is
constant, so s(t) is exact there; the arm is at rest at the start, the end and every corner of
the path (:func:`prepare_path`); q(s) is a cubic spline through the samples, one per smooth
piece (:class:`PiecewiseSpline`), and :func:`resample` samples it on a uniform time grid.
:func:`slow_to_limits` then slows the whole motion by one uniform factor until a law's check
of that grid passes. :mod:`harness.core.timelaw` (constant limits) and
:mod:`harness.core.torque_law` (each motor's pull-out torque) are the two laws.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from harness.core.kinematics import Arm
from harness.core.spline import NotAKnotSpline

__all__ = [
    "CORNER_DEG",
    "EPS",
    "PathSamples",
    "PiecewiseSpline",
    "backward_pass",
    "clip_to_joint_limits",
    "corners_of",
    "forward_pass",
    "max_x_of_rows",
    "prepare_path",
    "resample",
    "segment_times",
    "slow_to_limits",
]

FloatArray = NDArray[np.float64]

#: Below this a coefficient counts as zero.
EPS = 1e-12
#: A path that turns by more than this at one sample has a corner there [deg].
CORNER_DEG = 2.0


def corners_of(xy: FloatArray) -> NDArray[np.intp]:
    """Interior samples where the path turns by more than CORNER_DEG: tangent jumps."""
    d = np.diff(xy, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    turn = np.abs(np.diff(heading))
    sharp = np.flatnonzero(turn > math.radians(CORNER_DEG))
    # A corner between two samples shows at both: keep the sharper of each adjacent run.
    keep = [i for i in sharp if not (i - 1 in sharp and turn[i - 1] >= turn[i])]
    keep = [i for i in keep if not (i + 1 in sharp and turn[i + 1] > turn[i])]
    return np.asarray(keep, dtype=np.intp) + 1


def _split_rest_to_rest(
    q: FloatArray, xy: FloatArray, corners: NDArray[np.intp]
) -> tuple[FloatArray, FloatArray]:
    """Insert the midpoint of every segment that starts and ends at rest.

    The arm is at rest at the start, the end and every corner; a segment between two of them
    (a coarsely sampled path, a polyline with short legs) needs a sample inside it where it
    can move, or it could not be timed at all. The midpoint is joint-linear and on the chord,
    so the path itself does not change.
    """
    rest = np.zeros(q.shape[0], dtype=bool)
    rest[[0, -1]] = True
    rest[corners] = True
    both = np.flatnonzero(rest[:-1] & rest[1:])
    if both.size == 0:
        return q, xy
    q_mid = 0.5 * (q[both] + q[both + 1])
    xy_mid = 0.5 * (xy[both] + xy[both + 1])
    return np.insert(q, both + 1, q_mid, axis=0), np.insert(xy, both + 1, xy_mid, axis=0)


class PiecewiseSpline:
    """q(s) as C2 cubic splines between corners, C0 across them.

    A single spline through a corner would ring; one per smooth piece keeps the output on
    the path and lets the time law stop exactly at the corner.
    """

    def __init__(self, s: FloatArray, q: FloatArray, corners: NDArray[np.intp]) -> None:
        self.s = s
        self.bounds = np.concatenate([[0], corners, [s.size - 1]]).astype(int)
        self.pieces = [
            NotAKnotSpline(s[a : b + 1], q[a : b + 1])
            for a, b in zip(self.bounds[:-1], self.bounds[1:], strict=True)
        ]

    def derivatives(self) -> tuple[FloatArray, FloatArray]:
        """q'(s) [rad/cm] and q''(s) [rad/cm^2] at every sample; at a corner, those of the
        piece that starts there."""
        dq = np.empty((self.s.size, 2))
        ddq = np.empty((self.s.size, 2))
        for piece, a, b in zip(self.pieces, self.bounds[:-1], self.bounds[1:], strict=True):
            dq[a : b + 1] = piece(self.s[a : b + 1], 1)
            ddq[a : b + 1] = piece(self.s[a : b + 1], 2)
        for piece, a in zip(self.pieces[1:], self.bounds[1:-1], strict=True):
            dq[a], ddq[a] = piece(self.s[a], 1), piece(self.s[a], 2)
        return dq, ddq

    def __call__(self, s_query: FloatArray) -> FloatArray:
        idx = np.clip(
            np.searchsorted(self.s[self.bounds[1:-1]], s_query, side="right"),
            0,
            len(self.pieces) - 1,
        )
        out = np.empty((s_query.size, 2))
        for k, piece in enumerate(self.pieces):
            mask = idx == k
            if np.any(mask):
                out[mask] = piece(s_query[mask])
        return out


@dataclass(frozen=True)
class PathSamples:
    """A path ready to be timed.

    Attributes:
        s: arc length of the tip at each sample, shape (N,) [cm].
        ds: sample spacing, shape (N - 1,) [cm].
        q: joint angles at each sample, shape (N, 2) [rad].
        corners: the samples where the arm must be at rest besides the ends.
        q_of_s: the splines through the samples.
        dq: q'(s) at each sample, shape (N, 2) [rad/cm].
        ddq: q''(s) at each sample, shape (N, 2) [rad/cm^2].
    """

    s: FloatArray
    ds: FloatArray
    q: FloatArray
    corners: NDArray[np.intp]
    q_of_s: PiecewiseSpline
    dq: FloatArray
    ddq: FloatArray


def prepare_path(q: FloatArray, xy: FloatArray) -> PathSamples:
    """Check a path, add a sample inside every rest-to-rest segment, and fit q(s).

    Args:
        q: joint angles along the path, shape (N, 2) [rad].
        xy: tip positions along the path, shape (N, 2) [cm]; their arc length is s.

    Raises:
        ValueError: the path has fewer than 3 samples or repeats a point.
    """
    q = np.asarray(q, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if q.shape[0] < 3:
        raise ValueError(f"a path needs at least 3 samples to be timed (got {q.shape[0]})")
    ds = np.hypot(*np.diff(xy, axis=0).T)
    if np.any(ds <= 0.0):
        raise ValueError(f"the path repeats a point at sample {int(np.argmax(ds <= 0.0)) + 1}")
    q, xy = _split_rest_to_rest(q, xy, corners_of(xy))
    ds = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    corners = corners_of(xy)
    q_of_s = PiecewiseSpline(s, q, corners)
    dq, ddq = q_of_s.derivatives()
    return PathSamples(s, ds, q, corners, q_of_s, dq, ddq)


def max_x_of_rows(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Largest x at each sample for which some u satisfies every row ``a u + b x <= c``.

    Args:
        a, b, c: the rows' coefficients, shape (N, M) each; ``c >= 0``, so x = 0, u = 0 is
            feasible.

    Returns:
        The bound, shape (N,) (inf where the rows set none) [cm^2/s^2].
    """
    bound = np.full(a.shape[0], np.inf)
    lower = a < -EPS  # rows that bound u from below: u >= (c - b x) / a
    upper = a > EPS  # rows that bound u from above: u <= (c - b x) / a
    with np.errstate(divide="ignore", invalid="ignore"):
        # A row without u bounds x itself.
        free = ~lower & ~upper & (b > EPS)
        bound = np.minimum(bound, np.where(free, c / b, np.inf).min(axis=1))
        ca = np.where(lower | upper, c / a, 0.0)
        ba = np.where(lower | upper, b / a, 0.0)
        for k in range(a.shape[1]):
            for m in range(a.shape[1]):
                # (c_k - b_k x) / a_k <= (c_m - b_m x) / a_m for a lower row k, upper row m.
                both = lower[:, k] & upper[:, m]
                coef = ba[:, m] - ba[:, k]
                rhs = ca[:, m] - ca[:, k]
                bound = np.minimum(bound, np.where(both & (coef > EPS), rhs / coef, np.inf))
    out: FloatArray = np.maximum(bound, 0.0)
    return out


def backward_pass(
    ds: FloatArray, x_max: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray
) -> list[float]:
    """The largest x at each sample from which the arm can still reach rest at the end.

    Between samples i and i+1, x_{i+1} = x_i + 2 ds_i u_i; the arm can stop from x_i when the
    smallest u its rows allow, taken from x_i, leads to a reachable x_{i+1}: for every row
    with a < 0, x (1 - h b / a) <= K[i+1] - h c / a with h = 2 ds_i.

    Args:
        ds: sample spacing, shape (N - 1,) [cm].
        x_max: the bound of x at each sample, shape (N,) [cm^2/s^2].
        a, b, c: the rows ``a u + b x <= c`` at each sample, shape (N, M) each.
    """
    n = len(x_max)
    h = 2.0 * ds[:, None]
    a, b, c = a[:-1], b[:-1], c[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        coef = 1.0 - h * b / a
        shift = h * c / a
    # A row that sets no lower bound, or none that binds, gives inf: (K + inf) / 1.
    live = (a < -EPS) & (coef > EPS)
    coefs = np.where(live, coef, 1.0).tolist()
    shifts = np.where(live, shift, -np.inf).tolist()
    xm = x_max.tolist()
    reach = [0.0] * n
    for i in range(n - 2, -1, -1):
        bound = xm[i]
        nxt = reach[i + 1]
        for r, k in zip(shifts[i], coefs[i], strict=True):
            v = (nxt - r) / k
            if v < bound:
                bound = v
        reach[i] = bound if bound >= 0.0 else 0.0
    return reach


def forward_pass(
    ds: FloatArray, reach: list[float], a: FloatArray, b: FloatArray, c: FloatArray
) -> FloatArray:
    """x at each sample: from rest, as fast as the rows and the backward bound allow; at rest
    at the end.

    Args:
        ds: sample spacing, shape (N - 1,) [cm].
        reach: the backward pass's bound at each sample [cm^2/s^2].
        a, b, c: the rows ``a u + b x <= c`` at each sample, shape (N, M) each.
    """
    n = len(reach)
    up = a[:-1] > EPS  # rows that bound u from above: u <= (c - b x) / a
    # A row that sets no upper bound gives inf: (inf - 0 x) / 1.
    aa = np.where(up, a[:-1], 1.0).tolist()
    bb = np.where(up, b[:-1], 0.0).tolist()
    cc = np.where(up, c[:-1], np.inf).tolist()
    hs = (2.0 * ds).tolist()
    x = [0.0] * n
    for i in range(n - 1):
        xi = x[i]
        hi = math.inf
        for ak, bk, ck in zip(aa[i], bb[i], cc[i], strict=True):
            v = (ck - bk * xi) / ak
            if v < hi:
                hi = v
        nxt = min(reach[i + 1], xi + hs[i] * hi)
        x[i + 1] = nxt if nxt >= 0.0 else 0.0
    x[-1] = 0.0
    return np.asarray(x)


def segment_times(ds: FloatArray, x: FloatArray) -> FloatArray:
    """Duration of each segment with s'' constant in it, shape (N - 1,) [s].

    Raises:
        ValueError: a segment starts and ends at rest.
    """
    sdot = np.sqrt(x)
    both_rest = sdot[:-1] + sdot[1:] <= EPS
    if np.any(both_rest):
        i = int(np.argmax(both_rest))
        raise ValueError(f"the path has corners at both ends of segment {i}; it cannot be timed")
    out: FloatArray = 2.0 * ds / (sdot[:-1] + sdot[1:])
    return out


def resample(
    s: FloatArray,
    x: FloatArray,
    seg_t: FloatArray,
    q_of_s: PiecewiseSpline,
    q: FloatArray,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """Sample the timed path on a uniform grid from 0 to its end, at most ``dt`` apart [s]."""
    n = s.size
    ds = np.diff(s)
    sdot = np.sqrt(x)
    t_knots = np.concatenate([[0.0], np.cumsum(seg_t)])
    total = float(t_knots[-1])
    k = max(math.ceil(total / dt - 1e-9), 1) + 1
    t = np.linspace(0.0, total, k)
    # Inside a segment s'' is constant: s = s_i + v_i tau + (v_{i+1}^2 - v_i^2) tau^2 / (4 ds).
    seg = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, n - 2)
    tau = np.minimum(t - t_knots[seg], seg_t[seg])
    acc = (x[seg + 1] - x[seg]) / (2.0 * ds[seg])
    s_t = np.clip(s[seg] + sdot[seg] * tau + 0.5 * acc * tau * tau, s[seg], s[seg + 1])
    s_t[-1] = s[-1]
    q_t = q_of_s(s_t)
    q_t[[0, -1]] = q[[0, -1]]
    return t, q_t


def slow_to_limits(
    path: PathSamples,
    x: FloatArray,
    seg_t: FloatArray,
    dt: float,
    excess: Callable[[FloatArray, FloatArray], float],
    rounds: int,
) -> tuple[FloatArray, FloatArray, float]:
    """Sample the timed path, slowing it uniformly until ``excess`` of the grid is <= 1.

    The limits hold at the samples of the path; between them the output grid can exceed them
    by a few percent. Slowing the whole motion by a factor lam scales speeds by 1/lam and
    accelerations by 1/lam^2. ``excess(t, q_t)`` says by what factor lam must at least grow
    (<= 1: the grid is within the limits).

    Returns:
        (time_s, q_rad, lam): the grid [s], the joint angles on it [rad], and the factor.
    """
    lam = used = 1.0
    for _ in range(rounds):
        t, q_t = resample(path.s, x / lam**2, seg_t * lam, path.q_of_s, path.q, dt)
        used = lam
        worst = excess(t, q_t)
        if worst <= 1.0:
            break
        lam *= worst * 1.001
    return t, q_t, used


def clip_to_joint_limits(arm: Arm, q_t: FloatArray) -> FloatArray:
    """The joint angles inside the arm's joint limits [rad].

    The spline through the samples can overshoot a joint limit that the path touches (a
    reference path along the shoulder's limit): the motion stays inside the limits, and the
    motion certificate checks the clearance of what is written.
    """
    q_lo = np.array([arm.shoulder_limits[0], arm.elbow_limits[0]])
    q_hi = np.array([arm.shoulder_limits[1], arm.elbow_limits[1]])
    out: FloatArray = np.clip(q_t, q_lo, q_hi)
    return out

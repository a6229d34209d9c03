"""The time law: from a checked path to a timed joint trajectory.

Time law: time-optimal along the path (a discretised TOPP in the style of TOPP-RA). With s the
tip's arc length [cm] and x = (ds/dt)^2, each joint's speed is q'(s) ds/dt and its
acceleration q'(s) s'' + q''(s) x. A backward pass finds the largest x at every sample from
which the arm can still stop at the goal within the per-joint acceleration limits; a forward
pass from rest accelerates as hard as those limits and that bound allow. The arm starts and
stops at rest, and at any corner of the path. Between samples s'' is constant, so s(t) is
exact there; q(s) is a cubic spline through the path samples (one per smooth piece), and the
output samples it on a uniform time grid. Finally, where the finite differences of that grid
exceed a limit (by a few percent, between path samples), the whole motion is slowed by one
uniform factor until speeds and accelerations on the grid are within the limits.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from harness.core.kinematics import Arm, forward_kinematics
from harness.core.spline import NotAKnotSpline
from harness.core.trajectory import Trajectory

__all__ = [
    "DEFAULT_DT_S",
    "time_parameterise",
    "trajectory_from_path",
]


DEFAULT_DT_S = 0.01

FloatArray = NDArray[np.float64]


_EPS = 1e-12


CORNER_DEG = 2.0


def _corners(xy: FloatArray) -> NDArray[np.intp]:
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


class _PiecewiseSpline:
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
        """q'(s) and q''(s) at every sample; at a corner, those of the piece that starts there."""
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


def _max_x(dq: FloatArray, ddq: FloatArray, v_max: FloatArray, a_max: FloatArray) -> FloatArray:
    """Largest x = (ds/dt)^2 at each sample allowed by speed and by feasible accelerations."""
    n = dq.shape[0]
    bound = np.full(n, np.inf)
    mag = np.abs(dq)
    moving = mag > _EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.minimum(bound, np.where(moving, (v_max / mag) ** 2, np.inf).min(axis=1))
        # A joint whose q' is ~0 still needs |q'' x| <= a_max.
        still = np.where(~moving & (np.abs(ddq) > _EPS), a_max / np.abs(ddq), np.inf)
        bound = np.minimum(bound, still.min(axis=1))
        # Each joint allows s'' in [L_j(x), U_j(x)]; they must overlap: L_j(x) <= U_k(x).
        for j in range(2):
            for k in range(2):
                if j == k:
                    continue
                both = moving[:, j] & moving[:, k]
                c = ddq[:, k] / np.where(both, dq[:, k], 1) - ddq[:, j] / np.where(
                    both, dq[:, j], 1
                )
                rhs = a_max[k] / np.where(both, mag[:, k], 1) + a_max[j] / np.where(
                    both, mag[:, j], 1
                )
                bound = np.minimum(bound, np.where(both & (c > _EPS), rhs / c, np.inf))
    return bound


def _max_path_accel(x: float, dq: FloatArray, ddq: FloatArray, a_max: FloatArray) -> float:
    """Largest s'' [cm/s^2] that keeps every joint inside its acceleration limit at x."""
    hi = math.inf
    for j in range(2):
        a = float(dq[j])
        if abs(a) > _EPS:
            hi = min(hi, (-float(ddq[j]) * x + float(a_max[j]) * math.copysign(1.0, a)) / a)
    return hi


def time_parameterise(
    arm: Arm, q: FloatArray, xy: FloatArray, *, dt: float = DEFAULT_DT_S
) -> tuple[FloatArray, FloatArray]:
    """Time-optimal timing of a path under the arm's per-joint speed and acceleration limits.

    Args:
        arm: supplies ``max_velocity`` [rad/s] and ``max_acceleration`` [rad/s^2].
        q: joint angles along the path, shape (N, 2) [rad].
        xy: tip positions along the path, shape (N, 2) [cm]; their arc length is the path
            coordinate.
        dt: the output time step [s]; the grid is shortened so it ends exactly at the end.

    Returns:
        (time_s, q_rad): uniform times from 0 to the motion time, shape (K,) [s], and the
        joint angles at those times, shape (K, 2) [rad].

    Raises:
        ValueError: ``dt`` is not positive, or the path has fewer than 3 samples or repeats
            a point.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a positive time in s (got {dt!r})")
    q = np.asarray(q, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if q.shape[0] < 3:
        raise ValueError(f"a path needs at least 3 samples to be timed (got {q.shape[0]})")
    ds = np.hypot(*np.diff(xy, axis=0).T)
    if np.any(ds <= 0.0):
        raise ValueError(f"the path repeats a point at sample {int(np.argmax(ds <= 0.0)) + 1}")
    q, xy = _split_rest_to_rest(q, xy, _corners(xy))
    ds = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    corners = _corners(xy)
    q_of_s = _PiecewiseSpline(s, q, corners)
    dq, ddq = q_of_s.derivatives()
    v_max = np.asarray(arm.max_velocity)
    a_max = np.asarray(arm.max_acceleration)
    x_max = _max_x(dq, ddq, v_max, a_max)
    x_max[corners] = 0.0  # a corner of the path can only be passed at rest
    n = s.size

    # Backward pass: K[i] is the largest x from which the arm can still reach rest at the end.
    reach = np.empty(n)
    reach[-1] = 0.0
    for i in range(n - 2, -1, -1):
        bound = x_max[i]
        h = 2.0 * ds[i]
        for j in range(2):
            a = dq[i, j]
            if abs(a) <= _EPS:
                continue
            # x + h * L_j(x) <= K[i+1] with L_j(x) = -b x / a - a_max / |a|.
            coef = 1.0 - h * ddq[i, j] / a
            rhs = reach[i + 1] + h * a_max[j] / abs(a)
            if coef > _EPS:
                bound = min(bound, rhs / coef)
        reach[i] = max(bound, 0.0)

    # Forward pass from rest, as fast as the limits and the backward bound allow.
    x = np.empty(n)
    x[0] = 0.0
    for i in range(n - 1):
        hi = _max_path_accel(x[i], dq[i], ddq[i], a_max)
        x[i + 1] = max(min(reach[i + 1], x[i] + 2.0 * ds[i] * hi), 0.0)
    x[-1] = 0.0

    sdot = np.sqrt(x)
    both_rest = sdot[:-1] + sdot[1:] <= _EPS
    if np.any(both_rest):
        i = int(np.argmax(both_rest))
        raise ValueError(f"the path has corners at both ends of segment {i}; it cannot be timed")
    seg_t = 2.0 * ds / (sdot[:-1] + sdot[1:])

    # The limits hold at the samples of the path; between them the grid can exceed them by a
    # few percent. Slowing the whole motion uniformly by a factor lam scales speeds by 1/lam
    # and accelerations by 1/lam^2, which restores them on the output grid.
    lam = 1.0
    for _ in range(4):
        t, q_t = _resample(s, x / lam**2, seg_t * lam, q_of_s, q, dt)
        h = t[1] - t[0]
        v_ratio = (np.abs(np.diff(q_t, axis=0)) / h / v_max).max()
        a_ratio = (np.abs(np.diff(q_t, 2, axis=0)) / h**2 / a_max).max() if t.size > 2 else 0.0
        worst = max(v_ratio, math.sqrt(a_ratio))
        if worst <= 1.0:
            break
        lam *= worst * 1.001
    # The spline through the samples can overshoot a joint limit that the path touches (a
    # reference path along the shoulder's limit): the motion stays inside the limits, and
    # the motion certificate checks the clearance of what is written.
    q_lo = np.array([arm.shoulder_limits[0], arm.elbow_limits[0]])
    q_hi = np.array([arm.shoulder_limits[1], arm.elbow_limits[1]])
    return t, np.clip(q_t, q_lo, q_hi)


def _resample(
    s: FloatArray,
    x: FloatArray,
    seg_t: FloatArray,
    q_of_s: _PiecewiseSpline,
    q: FloatArray,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """Sample the timed path on a uniform grid from 0 to its end."""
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


def trajectory_from_path(
    arm: Arm,
    q: FloatArray,
    xy: FloatArray,
    meta: dict[str, Any],
    *,
    scenario_file: Path | None = None,
    dt: float = DEFAULT_DT_S,
) -> Trajectory:
    """Time a checked path (see :func:`time_parameterise`) into a :class:`Trajectory`."""
    t, q_t = time_parameterise(arm, q, xy, dt=dt)
    _, tip = forward_kinematics(arm, q_t)
    meta = {**meta, "dt_s": float(t[1] - t[0]), "time_law": "time-optimal (TOPP), rest to rest"}
    return Trajectory(time_s=t, q_rad=q_t, xy_cm=tip, meta=meta, scenario_file=scenario_file)

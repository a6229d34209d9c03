"""The torque-limited time law: time-optimal along the path under each motor's speed-dependent
pull-out torque, the scenario's joint speed limits, the step-rate limit and the pull-out
curve's range.

With s the tip's arc length [cm], u = s'' and x = (ds/dt)^2, the rigid-body torque a joint
needs is ``tau = M(q) (q' u + q'' x) + C(q, q') x = a(s) u + b(s) x`` (no friction). Its
friction moves to the limit's side: the motion is accepted when

    |tau_j| <= L_j(w) := pull-out_j(w) / safety_factor - damping_j w - coulomb_j,

w = |q'_j| sqrt(x) the joint's speed; since |tau + friction| <= |tau| + |friction| this is
sufficient for the torque check (:func:`harness.core.torque.torque_check`). L_j is piecewise
linear in w and not linear in x, so it is approximated from below by a line in w^2,

    Lt_j(w) = alpha_j - beta_j w^2 <= L_j(w) on [0, w_top_j],   beta_j >= 0,

w_top_j the smallest of the scenario's speed limit, the step-rate limit's speed and the pull-out
curve's last speed; beta_j maximises the mean of Lt_j over that range and alpha_j is then the
largest value that keeps Lt_j below L_j (exact on each linear piece of L_j,
:func:`fit_torque_limit`). The fit gives away at most ``error_nm = max (L_j - Lt_j)`` of torque
([N m], per joint: :class:`TorqueFit`, and the trajectory's ``meta["torque_fit"]``). The
constraints are then linear in (u, x), as TOPP-RA takes them:

    +-(a_j u + b_j x) + beta_j q'_j^2 x <= alpha_j,

and the discretisation, the passes and the resampling are those of the constant law
(:mod:`harness.core.topp`: s'' constant between samples, constraints at the samples, the arm at
rest at corners). Finally the whole motion is slowed by one uniform factor until the torque
check of the output grid (the exact, interpolated pull-out curve, the record's safety factor)
passes and its finite-difference speeds are within the limits.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from harness.core.drive import Drive, JointDrive
from harness.core.dynamics import inverse_dynamics
from harness.core.kinematics import Arm
from harness.core.topp import (
    backward_pass,
    clip_to_joint_limits,
    forward_pass,
    max_x_of_rows,
    prepare_path,
    segment_times,
    slow_to_limits,
)
from harness.core.torque import arm_dynamics_of, torque_check

__all__ = [
    "TORQUE_LAW",
    "TorqueFit",
    "TorqueTiming",
    "fit_torque_limit",
    "speed_limits_rad_s",
    "time_parameterise_torque",
    "torque_limit_nm",
    "torque_rows",
    "zero_torque_speed_rad_s",
]

FloatArray = NDArray[np.float64]

#: ``meta["time_law"]`` of a trajectory timed by this law.
TORQUE_LAW = "torque-limited time-optimal (TOPP), rest to rest"
_ROUNDS = 12  # uniform slow-downs at most; each one is the measured excess
_SEARCH_STEPS = 100  # golden-section steps of the fit's beta


@dataclass(frozen=True)
class TorqueFit:
    """A joint's torque limit as a line in w^2, below the exact one on [0, w_top].

    Attributes:
        joint: "shoulder" or "elbow".
        alpha_nm: Lt(0) [N m].
        beta_nms2: the slope in w^2 [N m s^2/rad^2], >= 0.
        w_top_rad_s: the end of the range the fit holds on [rad/s].
        error_nm: the most torque the fit gives away, max (L - Lt) over the range [N m].
        safety_factor: the pull-out torque is divided by this in L.
    """

    joint: str
    alpha_nm: float
    beta_nms2: float
    w_top_rad_s: float
    error_nm: float
    safety_factor: float

    def __call__(self, w_rad_s: FloatArray | float) -> FloatArray:
        """Lt(w) = alpha - beta w^2 at joint speeds w [rad/s], in [N m]."""
        w = np.asarray(w_rad_s, dtype=float)
        out: FloatArray = self.alpha_nm - self.beta_nms2 * w * w
        return out

    def as_meta(self) -> dict[str, Any]:
        """Its fields, for a trajectory's metadata."""
        return dataclasses.asdict(self)


def torque_limit_nm(
    jd: JointDrive, safety_factor: float, w_rad_s: FloatArray | float
) -> FloatArray:
    """L(w) = pull-out(w) / safety_factor - damping w - coulomb at joint speeds w >= 0 [N m]."""
    w = np.abs(np.asarray(w_rad_s, dtype=float))
    out: FloatArray = jd.available_torque_nm(w) / safety_factor - jd.damping_nms * w - jd.coulomb_nm
    return out


@lru_cache(maxsize=64)
def fit_torque_limit(jd: JointDrive, safety_factor: float, w_top_rad_s: float) -> TorqueFit:
    """The line in w^2 below ``torque_limit_nm`` on [0, w_top] with the largest mean.

    L is linear between the pull-out curve's points, so on each piece L + beta w^2 is a
    parabola whose least value is at an end or at its vertex; alpha(beta) is the least of
    those, concave in beta, and so is the mean alpha - beta w_top^2 / 3 that a golden-section
    search maximises. The error bound is the largest L - Lt at the pieces' ends (L - Lt is
    convex on each piece).

    Args:
        jd: the joint's drive.
        safety_factor: pull-out torque over the torque a motion may need.
        w_top_rad_s: the range's end [rad/s], at most the pull-out curve's last speed.

    Raises:
        ValueError: the range is empty or beyond the curve, or the motor cannot even hold its
            friction with the safety factor (alpha <= 0).
    """
    if not (0.0 < w_top_rad_s <= jd.top_speed_rad_s * (1.0 + 1e-12)):
        raise ValueError(
            f"{jd.joint}: the fit's range must end in (0, {jd.top_speed_rad_s:g}] rad/s "
            f"(got {w_top_rad_s!r})"
        )
    w_top = min(w_top_rad_s, jd.top_speed_rad_s)
    knots = np.asarray(jd.motor.pullout_rate_hz, dtype=float) * jd.full_step_rad
    w = np.unique(np.concatenate([[0.0, w_top], knots[knots < w_top]]))
    lim = torque_limit_nm(jd, safety_factor, w)
    slope = np.diff(lim) / np.diff(w)
    # The search calls alpha_of some 60 times on a handful of pieces: plain floats, not numpy
    # (whose per-call overhead would be most of the time), in the same order of operations.
    w_l, lim_l, slope_l = w.tolist(), lim.tolist(), slope.tolist()
    pieces = list(zip(w_l[:-1], w_l[1:], lim_l[:-1], slope_l, strict=True))

    def alpha_of(beta: float) -> float:
        best = min(lo + beta * wk * wk for wk, lo in zip(w_l, lim_l, strict=True))
        if beta > 0.0:
            for w0, w1, l0, sk in pieces:
                v = -sk / (2.0 * beta)
                if w0 < v < w1:
                    vertex = l0 + sk * (v - w0) + beta * v * v
                    if vertex < best:
                        best = vertex
        return best

    def mean_of(beta: float) -> float:
        return alpha_of(beta) - beta * w_top * w_top / 3.0

    # Beyond beta_hi the mean is below L's least value, which beta = 0 gives.
    lo, hi = 0.0, 3.0 * max(float(lim[0] - lim.min()), 0.0) / (w_top * w_top)
    g = (math.sqrt(5.0) - 1.0) / 2.0
    b1, b2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = mean_of(b1), mean_of(b2)
    for _ in range(_SEARCH_STEPS):
        if hi - lo <= 1e-12 * max(hi, 1.0):
            break
        if f1 < f2:
            lo, b1, f1 = b1, b2, f2
            b2 = lo + g * (hi - lo)
            f2 = mean_of(b2)
        else:
            hi, b2, f2 = b2, b1, f1
            b1 = hi - g * (hi - lo)
            f1 = mean_of(b1)
    beta = max(b1 if f1 >= f2 else b2, 0.0)
    if mean_of(0.0) >= mean_of(beta):
        beta = 0.0
    # A hair below the least value, so rounding cannot lift Lt above L.
    alpha = alpha_of(beta) - 1e-12 * max(abs(float(lim.max())), 1.0)
    if alpha <= 0.0:
        raise ValueError(
            f"{jd.joint}: its motor's pull-out torque over the safety factor {safety_factor:g} "
            f"does not cover the joint's friction; the torque law cannot move it"
        )
    error = float((lim - (alpha - beta * w * w)).max())
    return TorqueFit(jd.joint, alpha, beta, w_top, error, safety_factor)


def zero_torque_speed_rad_s(jd: JointDrive, safety_factor: float) -> float:
    """The lowest joint speed at which ``torque_limit_nm`` reaches 0 [rad/s]: the motor's
    pull-out torque over the safety factor is all spent on friction there, so the law
    cannot move the joint faster. The pull-out curve's last speed where the limit stays
    positive up to it; 0 where it is not positive even at rest."""
    knots = np.asarray(jd.motor.pullout_rate_hz, dtype=float) * jd.full_step_rad
    w = np.unique(np.concatenate([[0.0, jd.top_speed_rad_s], knots]))
    lim = torque_limit_nm(jd, safety_factor, w)
    if lim[0] <= 0.0:
        return 0.0
    below = np.flatnonzero(lim <= 0.0)
    if below.size == 0:
        return float(w[-1])
    k = int(below[0])  # L is linear between the knots: its zero on [w[k-1], w[k]]
    return float(w[k - 1] + (w[k] - w[k - 1]) * lim[k - 1] / (lim[k - 1] - lim[k]))


def speed_limits_rad_s(arm: Arm, drive: Drive) -> FloatArray:
    """Each joint's top speed: the least of the scenario's limit, the step-rate limit's speed,
    the pull-out curve's last speed and the speed at which friction takes all of the torque
    the safety factor leaves (:func:`zero_torque_speed_rad_s`; just below it), shape (2,)
    [rad/s]."""
    sf = drive.safety_factor
    out: FloatArray = np.array(
        [
            min(
                v,
                jd.step_rate_speed_rad_s,
                jd.top_speed_rad_s,
                zero_torque_speed_rad_s(jd, sf) * (1.0 - 1e-6),
            )
            for v, jd in zip(arm.max_velocity, drive.joints, strict=True)
        ]
    )
    return out


def torque_rows(
    arm: Arm, drive: Drive, q: FloatArray, dq: FloatArray, ddq: FloatArray,
    fits: tuple[TorqueFit, TorqueFit],
) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """The torque limits as rows ``A u + B x <= C`` at each sample, shape (N, 4) each.

    Row 2j and 2j+1 are ``+-(a_j u + b_j x) + beta_j q'_j^2 x <= alpha_j`` with
    ``a = M(q) q'`` and ``b = M(q) q'' + C(q, q') q'`` (friction-free inverse dynamics).

    Args:
        arm: the arm [cm].
        drive: the masses and inertias.
        q, dq, ddq: q, q'(s), q''(s) at the samples, shape (N, 2) [rad, rad/cm, rad/cm^2].
        fits: each joint's limit line.
    """
    dyn = dataclasses.replace(
        arm_dynamics_of(drive, arm), damping_nms=(0.0, 0.0), coulomb_nm=(0.0, 0.0)
    )
    a = inverse_dynamics(dyn, q, np.zeros_like(q), dq)
    b = inverse_dynamics(dyn, q, dq, ddq)
    beta = np.array([f.beta_nms2 for f in fits])
    alpha = np.array([f.alpha_nm for f in fits])
    speed = beta * dq * dq
    rows_a = np.stack([a[:, 0], -a[:, 0], a[:, 1], -a[:, 1]], axis=1)
    rows_b = np.stack(
        [
            b[:, 0] + speed[:, 0],
            speed[:, 0] - b[:, 0],
            b[:, 1] + speed[:, 1],
            speed[:, 1] - b[:, 1],
        ],
        axis=1,
    )
    rows_c = np.broadcast_to(np.repeat(alpha, 2), rows_a.shape)
    return rows_a, rows_b, rows_c


@dataclass(frozen=True)
class TorqueTiming:
    """A path timed by the torque law.

    Attributes:
        time_s: uniform times from 0 to the motion time, shape (K,) [s].
        q_rad: joint angles at those times, shape (K, 2) [rad].
        fits: each joint's limit line.
        slow_down: the final uniform slow-down factor (1: none).
        margin: the torque check's smallest margin of the output.
    """

    time_s: FloatArray
    q_rad: FloatArray
    fits: tuple[TorqueFit, TorqueFit]
    slow_down: float
    margin: float

    def meta(self) -> dict[str, Any]:
        """The law's entries of a trajectory's metadata."""
        return {
            "time_law": TORQUE_LAW,
            "torque_safety_factor": self.fits[0].safety_factor,
            "torque_fit_error_nm": [f.error_nm for f in self.fits],
            "torque_fit": [f.as_meta() for f in self.fits],
            "torque_slow_down": self.slow_down,
            "torque_margin": self.margin,
        }


def time_parameterise_torque(
    arm: Arm, drive: Drive, q: FloatArray, xy: FloatArray, *, dt: float = 0.01
) -> TorqueTiming:
    """Time-optimal timing of a path under the motors' torque and the joints' speed limits.

    Args:
        arm: the arm (its first link's length, its speed limits ``max_velocity``) [cm, rad/s].
        drive: the motors, the links' masses and the safety factor.
        q: joint angles along the path, shape (N, 2) [rad].
        xy: tip positions along the path, shape (N, 2) [cm]; their arc length is s.
        dt: the output time step [s].

    Raises:
        ValueError: ``dt`` is not positive, the path cannot be timed (see
            :func:`harness.core.topp.prepare_path`), or a motor cannot move its joint.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a positive time in s (got {dt!r})")
    path = prepare_path(q, xy)
    sf = drive.safety_factor
    v_lim = speed_limits_rad_s(arm, drive)
    for jd, v in zip(drive.joints, v_lim, strict=True):
        if v <= 0.0:
            raise ValueError(
                f"{jd.joint}: its motor's pull-out torque over the safety factor {sf:g} does "
                "not cover the joint's friction; the torque law cannot move it"
            )
    fits = (
        fit_torque_limit(drive.joints[0], sf, float(v_lim[0])),
        fit_torque_limit(drive.joints[1], sf, float(v_lim[1])),
    )
    rows = torque_rows(arm, drive, path.q, path.dq, path.ddq, fits)
    mag = np.abs(path.dq)
    with np.errstate(divide="ignore"):
        x_speed = np.where(mag > 0.0, (v_lim / mag) ** 2, np.inf).min(axis=1)
    x_max = np.minimum(x_speed, max_x_of_rows(*rows))
    x_max[path.corners] = 0.0  # a corner of the path can only be passed at rest
    reach = backward_pass(path.ds, x_max, *rows)
    x = forward_pass(path.ds, reach, *rows)
    seg_t = segment_times(path.ds, x)

    # The grid last checked, its torque margin and its largest speed over the limits.
    checked: list[tuple[FloatArray, float, float]] = []

    def excess(t: FloatArray, q_t: FloatArray) -> float:
        q_t = clip_to_joint_limits(arm, q_t)
        v_ratio = float((np.abs(np.diff(q_t, axis=0)) / (t[1] - t[0]) / v_lim).max())
        margin = torque_check(drive, arm, t, q_t).margin
        checked[:] = [(q_t, margin, v_ratio)]
        torque = 1.0 if margin >= sf else (math.sqrt(sf / margin) if margin > 0.0 else 2.0)
        return max(v_ratio, torque)

    t, q_t, lam = slow_to_limits(path, x, seg_t, dt, excess, rounds=_ROUNDS)
    # slow_to_limits returns the grid it checked last: its margin is known.
    q_t, margin, v_ratio = checked[0]
    if margin < sf or v_ratio > 1.0:
        raise ValueError(
            f"the torque law's output still needs {sf / margin if margin > 0 else math.inf:.3g} "
            f"times the torque or {v_ratio:.3g} times the speed it may have after {_ROUNDS} "
            "uniform slow-downs; the path cannot be timed within the motors' limits"
        )
    return TorqueTiming(t, q_t, fits, lam, margin)

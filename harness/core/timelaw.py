"""The time law: from a checked path to a timed joint trajectory.

Two laws, chosen by a scenario's ``[arm] time_law``. "constant" (the default, the paper's):
time-optimal along the path (a discretised TOPP in the style of TOPP-RA, the machinery of
:mod:`harness.core.topp`) under per-joint speed and acceleration limits. With s the tip's arc
length [cm] and x = (ds/dt)^2, each joint's speed is q'(s) ds/dt and its acceleration
q'(s) s'' + q''(s) x. A backward pass finds the largest x at every sample from
which the arm can still stop at the goal within the per-joint acceleration limits; a forward
pass from rest accelerates as hard as those limits and that bound allow. The arm starts and
stops at rest, and at any corner of the path. Between samples s'' is constant, so s(t) is
exact there; q(s) is a cubic spline through the path samples (one per smooth piece), and the
output samples it on a uniform time grid. Finally, where the finite differences of that grid
exceed a limit (by a few percent, between path samples), the whole motion is slowed by one
uniform factor until speeds and accelerations on the grid are within the limits.
"torque": time-optimal under each motor's speed-dependent pull-out torque instead of the
acceleration limits (:mod:`harness.core.torque_law`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from harness.core.drive import Drive, load_drive
from harness.core.kinematics import Arm, forward_kinematics
from harness.core.scenario_file import TIME_LAWS
from harness.core.topp import (
    EPS,
    backward_pass,
    clip_to_joint_limits,
    forward_pass,
    prepare_path,
    segment_times,
    slow_to_limits,
)
from harness.core.torque_law import time_parameterise_torque
from harness.core.trajectory import Trajectory

__all__ = [
    "DEFAULT_DT_S",
    "time_parameterise",
    "trajectory_from_path",
]


DEFAULT_DT_S = 0.01

FloatArray = NDArray[np.float64]

_EPS = EPS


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


def _acceleration_rows(
    dq: FloatArray, ddq: FloatArray, a_max: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The acceleration limits as rows ``a u + b x <= c``: +-(q'_j u + q''_j x) <= a_max_j."""
    a = np.stack([dq[:, 0], -dq[:, 0], dq[:, 1], -dq[:, 1]], axis=1)
    b = np.stack([ddq[:, 0], -ddq[:, 0], ddq[:, 1], -ddq[:, 1]], axis=1)
    c = np.broadcast_to(np.repeat(a_max, 2), a.shape)
    return a, b, c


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
    path = prepare_path(q, xy)
    v_max = np.asarray(arm.max_velocity)
    a_max = np.asarray(arm.max_acceleration)
    x_max = _max_x(path.dq, path.ddq, v_max, a_max)
    x_max[path.corners] = 0.0  # a corner of the path can only be passed at rest
    rows = _acceleration_rows(path.dq, path.ddq, a_max)
    reach = backward_pass(path.ds, x_max, *rows)
    x = forward_pass(path.ds, reach, *rows)
    seg_t = segment_times(path.ds, x)

    def excess(t: FloatArray, q_t: FloatArray) -> float:
        h = t[1] - t[0]
        v_ratio = (np.abs(np.diff(q_t, axis=0)) / h / v_max).max()
        a_ratio = (np.abs(np.diff(q_t, 2, axis=0)) / h**2 / a_max).max() if t.size > 2 else 0.0
        return float(max(v_ratio, math.sqrt(a_ratio)))

    t, q_t, _ = slow_to_limits(path, x, seg_t, dt, excess, rounds=4)
    return t, clip_to_joint_limits(arm, q_t)


def trajectory_from_path(
    arm: Arm,
    q: FloatArray,
    xy: FloatArray,
    meta: dict[str, Any],
    *,
    scenario_file: Path | None = None,
    dt: float = DEFAULT_DT_S,
    time_law: str = "constant",
    drive: Drive | None = None,
) -> Trajectory:
    """Time a checked path into a :class:`Trajectory` with one of the :data:`TIME_LAWS`.

    Args:
        arm: the arm and its limits.
        q: joint angles along the path, shape (N, 2) [rad].
        xy: tip positions along the path, shape (N, 2) [cm].
        meta: the trajectory's metadata; ``dt_s`` and ``time_law`` are added (the torque
            law adds its safety factor and fit, see
            :func:`harness.core.torque_law.time_parameterise_torque`).
        scenario_file: the scenario the trajectory belongs to.
        dt: the output time step [s].
        time_law: "constant" (:func:`time_parameterise`) or "torque".
        drive: the torque law's motors and masses (default: the shipped hardware record).

    Raises:
        ValueError: an unknown ``time_law``, or a path that cannot be timed.
    """
    if time_law == "constant":
        t, q_t = time_parameterise(arm, q, xy, dt=dt)
        law: dict[str, Any] = {"time_law": "time-optimal (TOPP), rest to rest"}
    elif time_law == "torque":
        timed = time_parameterise_torque(arm, drive or load_drive(), q, xy, dt=dt)
        t, q_t = timed.time_s, timed.q_rad
        law = timed.meta()
    else:
        raise ValueError(f"time_law must be one of {', '.join(TIME_LAWS)} (got {time_law!r})")
    _, tip = forward_kinematics(arm, q_t)
    meta = {**meta, "dt_s": float(t[1] - t[0]), **law}
    return Trajectory(time_s=t, q_rad=q_t, xy_cm=tip, meta=meta, scenario_file=scenario_file)

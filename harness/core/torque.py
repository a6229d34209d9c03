"""The torque check of a timed trajectory: what each joint's motion needs against what its
stepper can give at that moment's step rate.

At every sample the joint speeds and accelerations are finite differences of the samples
(central, second order where the grid is uneven), the required torques the arm's inverse
dynamics with friction (:func:`harness.core.dynamics.inverse_dynamics`), and the available
torque each motor's pull-out torque at its step rate, through the drive's ratio
(:meth:`harness.core.drive.JointDrive.available_torque_nm`). The margin is available over
required; a motion is accepted when its smallest margin is at least the record's safety factor.
A stepper asked for more than its pull-out torque loses steps without a sign, so this check runs
before anything moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from harness.core.drive import Drive
from harness.core.dynamics import ArmDynamics, inverse_dynamics
from harness.core.kinematics import Arm
from harness.core.units import CM_PER_M

__all__ = [
    "JointTorque",
    "TorqueReport",
    "arm_dynamics_of",
    "joint_rates",
    "torque_check",
]

FloatArray = NDArray[np.float64]
_TINY_NM = 1e-12  # a required torque below this needs no motor: its margin is infinite


def arm_dynamics_of(drive: Drive, arm: Arm) -> ArmDynamics:
    """The dynamics of ``arm`` (its first link's length, cm converted to m) with the drive's
    masses, rotor inertias and friction."""
    return drive.dynamics(l1_m=arm.link_lengths[0] / CM_PER_M)


def joint_rates(time_s: FloatArray, q_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Joint speeds and accelerations of sampled motion, shape (N, 2) each [rad/s, rad/s^2].

    Speeds are central differences (one-sided at the ends); accelerations the three-point
    second difference, which on an even grid is (q[i+1] - 2 q[i] + q[i-1]) / h^2, and at each
    end that of its neighbour.

    Raises:
        ValueError: fewer than 3 samples, or times that do not increase.
    """
    t = np.asarray(time_s, dtype=float)
    q = np.asarray(q_rad, dtype=float)
    if t.ndim != 1 or q.shape != (t.size, 2) or t.size < 3:
        raise ValueError(f"need times (N,) and angles (N, 2), N >= 3 (got {t.shape}, {q.shape})")
    h = np.diff(t)
    if np.any(h <= 0.0):
        raise ValueError(f"times must increase (sample {int(np.argmax(h <= 0.0)) + 1})")
    slope = np.diff(q, axis=0) / h[:, None]
    qd = np.empty_like(q)
    h1, h2 = h[:-1, None], h[1:, None]
    qd[1:-1] = (slope[:-1] * h2 + slope[1:] * h1) / (h1 + h2)
    qd[0], qd[-1] = slope[0], slope[-1]
    qdd = np.empty_like(q)
    qdd[1:-1] = 2.0 * (slope[1:] - slope[:-1]) / (h1 + h2)
    qdd[0], qdd[-1] = qdd[1], qdd[-2]
    return qd, qdd


@dataclass(frozen=True)
class JointTorque:
    """One joint's torques over a motion.

    Attributes:
        joint: "shoulder" or "elbow".
        peak_required_nm: largest |required torque| [N m].
        peak_time_s: when it is needed [s].
        available_at_peak_nm: the pull-out torque at that moment's step rate [N m].
        min_margin: smallest available / |required| (inf when the joint needs no torque).
        min_margin_time_s: when it occurs [s].
        required_at_min_nm: |required torque| then [N m].
        available_at_min_nm: available torque then [N m].
        step_rate_at_min_hz: the motor's full-step rate then [full steps/s].
    """

    joint: str
    peak_required_nm: float
    peak_time_s: float
    available_at_peak_nm: float
    min_margin: float
    min_margin_time_s: float
    required_at_min_nm: float
    available_at_min_nm: float
    step_rate_at_min_hz: float


@dataclass(frozen=True)
class TorqueReport:
    """The torque check of one motion.

    Attributes:
        joints: (shoulder, elbow).
        safety_factor: the margin the motion must keep.
    """

    joints: tuple[JointTorque, JointTorque]
    safety_factor: float

    @property
    def margin(self) -> float:
        """The smallest margin over both joints."""
        return min(j.min_margin for j in self.joints)

    @property
    def ok(self) -> bool:
        """Whether every sample keeps the safety factor."""
        return self.margin >= self.safety_factor

    @property
    def worst(self) -> JointTorque:
        """The joint with the smallest margin."""
        return min(self.joints, key=lambda j: j.min_margin)

    def summary(self) -> str:
        """One line per joint: peak required torque, pull-out torque then, smallest margin."""
        lines = [f"torque check (pull-out / required >= {self.safety_factor:g}):"]
        for j in self.joints:
            lines.append(
                f"  {j.joint:8s} peak {j.peak_required_nm:.3f} N m at {j.peak_time_s:.3f} s "
                f"(pull-out there {j.available_at_peak_nm:.3f} N m); smallest margin "
                f"{_margin_text(j.min_margin)} at {j.min_margin_time_s:.3f} s"
            )
        lines.append(f"  margin {_margin_text(self.margin)}: {'ok' if self.ok else 'REFUSED'}")
        return "\n".join(lines)

    def refusal(self) -> str:
        """Why the motion is refused: the joint, the time and both torques."""
        j = self.worst
        beyond = (
            " (its step rate is beyond the pull-out curve's last point)"
            if j.available_at_min_nm == 0.0
            else ""
        )
        return (
            f"the {j.joint} needs {j.required_at_min_nm:.3f} N m at {j.min_margin_time_s:.3f} s "
            f"but its motor's pull-out torque at {j.step_rate_at_min_hz:.0f} full steps/s is "
            f"{j.available_at_min_nm:.3f} N m{beyond}: margin {_margin_text(j.min_margin)}, "
            f"below the safety factor {self.safety_factor:g}; slow the trajectory down "
            f"(or time it with the torque law) so that the motor does not lose steps"
        )


def _margin_text(margin: float) -> str:
    return "inf" if math.isinf(margin) else f"{margin:.2f}"


def required_torques(
    drive: Drive, arm: Arm, time_s: FloatArray, q_rad: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Required joint torques and joint speeds of a sampled motion, shape (N, 2) each
    [N m, rad/s]."""
    qd, qdd = joint_rates(time_s, q_rad)
    return inverse_dynamics(arm_dynamics_of(drive, arm), q_rad, qd, qdd), qd


def torque_check(drive: Drive, arm: Arm, time_s: FloatArray, q_rad: FloatArray) -> TorqueReport:
    """Check a sampled motion's torques against the motors' pull-out curves.

    Args:
        drive: the motors, the links' masses and the safety factor.
        arm: the arm (its first link's length) [cm].
        time_s: sample times, increasing, shape (N,) [s].
        q_rad: joint angles, shape (N, 2) [rad].
    """
    t = np.asarray(time_s, dtype=float)
    tau, qd = required_torques(drive, arm, t, q_rad)
    need = np.abs(tau)
    out = []
    for j, jd in enumerate(drive.joints):
        available = jd.available_torque_nm(qd[:, j])
        with np.errstate(divide="ignore", invalid="ignore"):
            margin = np.where(need[:, j] > _TINY_NM, available / need[:, j], np.inf)
        k = int(np.argmax(need[:, j]))
        m = int(np.argmin(margin))
        out.append(
            JointTorque(
                joint=jd.joint,
                peak_required_nm=float(need[k, j]),
                peak_time_s=float(t[k]),
                available_at_peak_nm=float(available[k]),
                min_margin=float(margin[m]),
                min_margin_time_s=float(t[m]),
                required_at_min_nm=float(need[m, j]),
                available_at_min_nm=float(available[m]),
                step_rate_at_min_hz=float(jd.full_step_rate_hz(qd[m, j])),
            )
        )
    return TorqueReport((out[0], out[1]), drive.safety_factor)

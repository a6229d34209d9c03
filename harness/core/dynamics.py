"""The planar 2R arm's rigid-body dynamics: mass matrix, Coriolis and centrifugal terms, joint
friction, and the joint torques a motion needs (inverse dynamics).

The joints turn about vertical axes, so gravity does no work in the plane and has no torque
here. Units are SI, as in the MuJoCo model (``models/planar2r.xml``): metres, kilograms,
radians, seconds; torques in N m. Link ``i`` has mass ``m_i``, its centre of mass ``c_i`` along
the link from its joint, and ``I_i`` its moment of inertia about the vertical axis through
that centre; ``armature_i`` is the rotor inertia reflected through the drive's ratio
(rotor inertia x ratio^2) that the joint feels on top; ``damping_i`` is viscous friction and
``coulomb_i`` dry friction, both at the joint.

With ``l1`` the first link's length and ``h = m2 l1 c2 sin(q2)``::

    M11 = I1 + m1 c1^2 + I2 + m2 (l1^2 + c2^2 + 2 l1 c2 cos q2) + armature_1
    M12 = M21 = I2 + m2 (c2^2 + l1 c2 cos q2)
    M22 = I2 + m2 c2^2 + armature_2
    tau1 = M11 qdd1 + M12 qdd2 - h (2 qd1 qd2 + qd2^2) + damping_1 qd1 + coulomb_1 sign(qd1)
    tau2 = M21 qdd1 + M22 qdd2 + h qd1^2 + damping_2 qd2 + coulomb_2 sign(qd2)

Each armature sits on its own joint alone, as MuJoCo's does: the elbow motor's rotor, riding
on link 1, also turns with the shoulder, which adds its own inertia (not times ratio^2) to
M11 and M12; that is left out (8.2e-6 kg m^2 for the shipped Nema-17, against an M11 of
about 0.07 kg m^2), while the motor's mass and its inertia about its axis belong to link 1's
numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["ArmDynamics", "inverse_dynamics", "mass_matrix"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ArmDynamics:
    """The dynamic parameters of the two links and their joints (SI units).

    Attributes:
        l1_m: first link's length, joint to joint [m].
        m1_kg, m2_kg: link masses [kg].
        c1_m, c2_m: each link's centre of mass, along the link from its joint [m].
        i1_kgm2, i2_kgm2: each link's moment of inertia about the vertical axis through its
            centre of mass [kg m^2].
        armature_kgm2: reflected rotor inertia at each joint [kg m^2].
        damping_nms: viscous friction at each joint [N m s/rad].
        coulomb_nm: dry (Coulomb) friction at each joint [N m].
    """

    l1_m: float
    m1_kg: float
    m2_kg: float
    c1_m: float
    c2_m: float
    i1_kgm2: float
    i2_kgm2: float
    armature_kgm2: tuple[float, float] = (0.0, 0.0)
    damping_nms: tuple[float, float] = (0.0, 0.0)
    coulomb_nm: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        scalars = {
            "l1_m": self.l1_m, "m1_kg": self.m1_kg, "m2_kg": self.m2_kg,
            "i1_kgm2": self.i1_kgm2, "i2_kgm2": self.i2_kgm2,
        }  # fmt: skip
        pairs = {
            "armature_kgm2": self.armature_kgm2,
            "damping_nms": self.damping_nms,
            "coulomb_nm": self.coulomb_nm,
        }
        for name, value in [*scalars.items(), *((k, v) for k, p in pairs.items() for v in p)]:
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0 (got {value!r})")
        for name, pair in pairs.items():
            if len(pair) != 2:
                raise ValueError(f"{name} needs one value per joint (got {pair!r})")


def _states(*arrays: FloatArray) -> list[FloatArray]:
    out = [np.atleast_2d(np.asarray(a, dtype=float)) for a in arrays]
    shape = out[0].shape
    if len(shape) != 2 or shape[1] != 2 or any(a.shape != shape for a in out):
        raise ValueError(f"joint arrays must all be shape (N, 2) (got {[a.shape for a in out]})")
    return out


def mass_matrix(dyn: ArmDynamics, q: FloatArray) -> FloatArray:
    """The joint-space mass matrix at each pose, shape (N, 2, 2) [kg m^2].

    Args:
        dyn: the arm's parameters.
        q: joint angles, shape (N, 2) or (2,) [rad].
    """
    (q,) = _states(q)
    cos2 = np.cos(q[:, 1])
    m2, l1, c2 = dyn.m2_kg, dyn.l1_m, dyn.c2_m
    out = np.empty((q.shape[0], 2, 2))
    out[:, 0, 0] = (
        dyn.i1_kgm2 + dyn.m1_kg * dyn.c1_m**2 + dyn.i2_kgm2
        + m2 * (l1**2 + c2**2 + 2.0 * l1 * c2 * cos2) + dyn.armature_kgm2[0]
    )  # fmt: skip
    out[:, 0, 1] = out[:, 1, 0] = dyn.i2_kgm2 + m2 * (c2**2 + l1 * c2 * cos2)
    out[:, 1, 1] = dyn.i2_kgm2 + m2 * c2**2 + dyn.armature_kgm2[1]
    return out


def inverse_dynamics(
    dyn: ArmDynamics, q: FloatArray, qd: FloatArray, qdd: FloatArray
) -> FloatArray:
    """The joint torques that give the accelerations ``qdd`` at each state, shape (N, 2) [N m].

    Args:
        dyn: the arm's parameters.
        q: joint angles, shape (N, 2) [rad].
        qd: joint speeds, shape (N, 2) [rad/s].
        qdd: joint accelerations, shape (N, 2) [rad/s^2].
    """
    q, qd, qdd = _states(q, qd, qdd)
    inertial = np.einsum("nij,nj->ni", mass_matrix(dyn, q), qdd)
    h = dyn.m2_kg * dyn.l1_m * dyn.c2_m * np.sin(q[:, 1])
    coriolis = np.stack([-h * (2.0 * qd[:, 0] * qd[:, 1] + qd[:, 1] ** 2), h * qd[:, 0] ** 2], 1)
    friction = np.asarray(dyn.damping_nms) * qd + np.asarray(dyn.coulomb_nm) * np.sign(qd)
    out: FloatArray = inertial + coriolis + friction
    return out

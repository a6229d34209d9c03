"""Kinematics of the 2R planar arm: forward, the paper's geometric inverse, joint limits.

Lengths are in cm and angles in rad. Joint angles follow the paper's Eq. (1)-(2): theta1 is
the shoulder angle from the x axis, theta2 the elbow angle relative to link 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from harness.core.errors import FieldError, ReachError

__all__ = [
    "Arm",
    "Elbow",
    "elbow_down_ik",
    "elbow_up_ik",
    "forward_kinematics",
    "inverse_kinematics",
]

FloatArray = NDArray[np.float64]


class Elbow(StrEnum):
    """Which of the two inverse-kinematics branches the arm uses."""

    UP = "elbow-up"
    DOWN = "elbow-down"


def _limits(field: str, value: tuple[float, float]) -> tuple[float, float]:
    if len(value) != 2:
        raise FieldError(field, "must be a pair [lower, upper] [rad]", list(value))
    lo, hi = float(value[0]), float(value[1])
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise FieldError(field, "must be finite [rad]", [lo, hi])
    if lo >= hi:
        raise FieldError(field, "lower limit must be below the upper limit", [lo, hi])
    return (lo, hi)


def _positive_pair(field: str, value: tuple[float, float], unit: str) -> tuple[float, float]:
    if len(value) != 2:
        raise FieldError(field, f"must be a pair [shoulder, elbow] [{unit}]", list(value))
    pair = (float(value[0]), float(value[1]))
    if not all(math.isfinite(v) and v > 0.0 for v in pair):
        raise FieldError(field, f"must be positive and finite [{unit}]", list(pair))
    return pair


@dataclass(frozen=True)
class Arm:
    """A 2R planar arm with its base at the origin.

    Attributes:
        link_lengths: (l1, l2), shoulder-to-elbow and elbow-to-tip [cm].
        link_radius: radius of each link's capsule for collision [cm]; 0 = the paper's lines.
        shoulder_limits: (lower, upper) of theta1 [rad].
        elbow_limits: (lower, upper) of theta2 [rad].
        elbow: the inverse-kinematics branch the planners use.
        max_velocity: per-joint speed limit (shoulder, elbow) [rad/s].
        max_acceleration: per-joint acceleration limit (shoulder, elbow) [rad/s^2].
    """

    link_lengths: tuple[float, float] = (30.0, 20.0)
    link_radius: float = 0.0
    shoulder_limits: tuple[float, float] = (-2.0 * math.pi, 2.0 * math.pi)
    elbow_limits: tuple[float, float] = (-2.0 * math.pi, 2.0 * math.pi)
    elbow: Elbow = Elbow.UP
    max_velocity: tuple[float, float] = (1.0, 1.0)
    max_acceleration: tuple[float, float] = (2.0, 2.0)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "link_lengths", _positive_pair("link_lengths", self.link_lengths, "cm"))
        r = float(self.link_radius)
        if not math.isfinite(r) or r < 0.0:
            raise FieldError("link_radius", "must be a finite length >= 0 [cm]", self.link_radius)
        set_(self, "link_radius", r)
        set_(self, "shoulder_limits", _limits("shoulder_limits", self.shoulder_limits))
        set_(self, "elbow_limits", _limits("elbow_limits", self.elbow_limits))
        try:
            set_(self, "elbow", Elbow(self.elbow))
        except ValueError:
            choices = ", ".join(e.value for e in Elbow)
            raise FieldError("configuration", f"must be one of {choices}", self.elbow) from None
        set_(self, "max_velocity", _positive_pair("max_velocity", self.max_velocity, "rad/s"))
        set_(
            self,
            "max_acceleration",
            _positive_pair("max_acceleration", self.max_acceleration, "rad/s^2"),
        )

    @property
    def reach(self) -> float:
        """Outer radius of the workspace, l1 + l2 [cm]."""
        return self.link_lengths[0] + self.link_lengths[1]

    @property
    def inner_radius(self) -> float:
        """Radius of the geometric inner hole, |l1 - l2| [cm] (joint limits may widen it)."""
        return abs(self.link_lengths[0] - self.link_lengths[1])

    @property
    def effective_inner_radius(self) -> float:
        """Inner radius [cm] once the elbow limits are applied: the smallest reachable R."""
        l1, l2 = self.link_lengths
        lo, hi = self.elbow_limits
        # R^2 = l1^2 + l2^2 + 2 l1 l2 cos(theta2): smallest where |theta2| is largest allowed.
        largest = min(max(abs(lo), abs(hi)), math.pi)
        return math.sqrt(max(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(largest), 0.0))

    def within_limits(self, q: FloatArray) -> NDArray[np.bool_]:
        """Whether each joint pose of shape (..., 2) [rad] lies inside both joint ranges."""
        q = np.asarray(q, dtype=float)
        lo = np.array([self.shoulder_limits[0], self.elbow_limits[0]])
        hi = np.array([self.shoulder_limits[1], self.elbow_limits[1]])
        return np.all((q >= lo) & (q <= hi), axis=-1)


def forward_kinematics(arm: Arm, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Elbow and tip positions of joint poses (paper Eq. 1-2).

    Args:
        arm: the arm.
        q: joint angles (theta1, theta2), shape (..., 2) [rad].

    Returns:
        (elbow, tip), each shape (..., 2) [cm].
    """
    q = np.asarray(q, dtype=float)
    l1, l2 = arm.link_lengths
    t1 = q[..., 0]
    t12 = t1 + q[..., 1]
    elbow = np.stack([l1 * np.cos(t1), l1 * np.sin(t1)], axis=-1)
    tip = elbow + np.stack([l2 * np.cos(t12), l2 * np.sin(t12)], axis=-1)
    return elbow, tip


def _ik(arm: Arm, xy: FloatArray, sign: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    xy = np.asarray(xy, dtype=float)
    l1, l2 = arm.link_lengths
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    cos_alpha = (l1 * l1 + l2 * l2 - r2) / (2.0 * l1 * l2)
    reachable = np.abs(cos_alpha) <= 1.0 + 1e-12
    alpha = np.arccos(np.clip(cos_alpha, -1.0, 1.0))  # Eq. (4): the angle between the links
    theta2 = sign * (alpha - np.pi)  # Eq. (6); sign -1 mirrors it for elbow-down
    psi = np.arctan2(l2 * np.sin(theta2), l1 + l2 * np.cos(theta2))  # Eq. (8) with atan2
    theta1 = np.arctan2(y, x) - psi
    return np.stack([theta1, theta2], axis=-1), reachable


def _check_ik(arm: Arm, xy: FloatArray, q: FloatArray, reachable: NDArray[np.bool_]) -> None:
    bad = ~reachable
    if np.any(bad):
        i = int(np.flatnonzero(bad.ravel())[0])
        p = np.asarray(xy, dtype=float).reshape(-1, 2)[i]
        r = float(np.hypot(*p))
        raise ReachError(
            f"point {i} ({p[0]:.4g}, {p[1]:.4g}) cm is out of reach: R = {r:.4g} cm, the arm "
            f"reaches {arm.inner_radius:.4g} to {arm.reach:.4g} cm"
        )
    inside = arm.within_limits(q)
    if not np.all(inside):
        i = int(np.flatnonzero(~inside.ravel())[0])
        p = np.asarray(xy, dtype=float).reshape(-1, 2)[i]
        qq = q.reshape(-1, 2)[i]
        raise ReachError(
            f"point {i} ({p[0]:.4g}, {p[1]:.4g}) cm needs joint angles "
            f"({qq[0]:.4f}, {qq[1]:.4f}) rad, outside the limits "
            f"shoulder {arm.shoulder_limits}, elbow {arm.elbow_limits} rad"
        )


def elbow_up_ik(arm: Arm, xy: FloatArray, *, check: bool = True) -> FloatArray:
    """The paper's geometric elbow-up inverse kinematics (Eq. 3-8), theta2 <= 0.

    Args:
        arm: the arm.
        xy: tip positions, shape (..., 2) [cm].
        check: raise on points out of reach or out of the joint limits.

    Returns:
        Joint angles (theta1, theta2), shape (..., 2) [rad]; theta1 is the angle of the point
        minus psi, so it lies in (-pi, 2 pi).

    Raises:
        ReachError: with ``check``, naming the first point out of reach or out of limits.
    """
    q, ok = _ik(arm, xy, 1.0)
    if check:
        _check_ik(arm, xy, q, ok)
    return q


def elbow_down_ik(arm: Arm, xy: FloatArray, *, check: bool = True) -> FloatArray:
    """The elbow-down twin of :func:`elbow_up_ik`, theta2 >= 0; same arguments and errors."""
    q, ok = _ik(arm, xy, -1.0)
    if check:
        _check_ik(arm, xy, q, ok)
    return q


def inverse_kinematics(arm: Arm, xy: FloatArray, *, check: bool = True) -> FloatArray:
    """Inverse kinematics on the arm's configured branch (``arm.elbow``)."""
    ik = elbow_up_ik if arm.elbow is Elbow.UP else elbow_down_ik
    return ik(arm, xy, check=check)

"""Continuous collision certificate: the arm's clearance over the whole motion, not its samples.

Between two consecutive poses the arm is taken to move linearly in joint space (what the
steppers do between two trajectory samples). Over a joint step ``dq`` no point of link 1
moves further than ``l1 |dq1|`` and no point of link 2 further than
``l1 |dq1| + l2 |dq1 + dq2|``; a link's signed clearance to a convex obstacle changes by at
most that displacement. So with clearances ``c_a`` and ``c_b`` at the two ends and a bound
``D`` on the displacement over the step, the clearance anywhere on the step is at least
``(c_a + c_b - D) / 2``. Steps whose bound is too low are split at their middle until the
bound holds (certified), a pose in between collides (refuted), or the split depth runs out
(not certified, reported as a failure: the certificate is conservative).

"Keeps the margin" is the margin rule of :mod:`harness.core.collision`, the same function the
classifier and the compiled checker apply: a clearance > 0 and >= the margin. The
certificate measures clearances with the numpy geometry (:func:`link_clearance`), which the
compiled checker equals (tested), so that a curve planner's run never imports numba.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from harness.core.collision import keeps_margin, link_clearance
from harness.core.geometry import Obstacle
from harness.core.kinematics import Arm

__all__ = [
    "MotionCertificate",
    "certify_joint_path",
    "link_displacement_bound",
    "link_displacement_per_rad",
]

FloatArray = NDArray[np.float64]

#: How close [cm] the certified lower bound is driven to the smallest clearance found.
DEFAULT_TOLERANCE_CM = 1e-3
#: Halvings of one trajectory step at most (2**-40 of a step is far below a micro-step).
MAX_DEPTH = 40


@dataclass(frozen=True)
class MotionCertificate:
    """What :func:`certify_joint_path` proved about a joint-linear motion.

    Attributes:
        ok: the whole motion keeps ``margin_cm`` (the margin rule: a clearance > 0 and
            >= ``margin_cm``) and stays inside the joint limits.
        min_clearance_cm: a lower bound on the clearance of either link to any obstacle over
            the whole motion, samples and between [cm] (``inf`` without obstacles). Within
            ``tolerance_cm`` of the true minimum unless the depth ran out.
        min_sample_clearance_cm: the smallest clearance at any evaluated pose [cm]: an upper
            bound on the true minimum.
        margin_cm: the clearance asked for [cm].
        first_bad_segment: index i of the first step q[i] -> q[i+1] that is not certified, or
            -1 when ``ok``.
        reason: why the motion is not certified, or "" when ``ok``.
        evaluations: poses whose clearance was computed (samples and midpoints).
    """

    ok: bool
    min_clearance_cm: float
    min_sample_clearance_cm: float
    margin_cm: float
    first_bad_segment: int
    reason: str
    evaluations: int


def link_displacement_bound(arm: Arm, dq: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Largest distance [cm] any point of each link moves over joint-linear steps ``dq``.

    Args:
        arm: the arm (its link lengths).
        dq: joint steps, shape (..., 2) [rad].

    Returns:
        (link1, link2), each of shape (...) [cm].
    """
    l1, l2 = arm.link_lengths
    d1 = np.abs(dq[..., 0])
    return l1 * d1, l1 * d1 + l2 * np.abs(dq[..., 0] + dq[..., 1])


def link_displacement_per_rad(arm: Arm) -> float:
    """Largest distance [cm] any point of the arm moves per radian of joint-space step.

    The largest value of :func:`link_displacement_bound` over steps of unit Euclidean length:
    link 2's bound l1 |u1| + l2 |u1 + u2| is at most (l1 + l2) |u1| + l2 |u2|, whose largest
    value on the unit circle is sqrt((l1 + l2)^2 + l2^2) (Cauchy-Schwarz), reached where the
    two bounds agree (u1 and u2 of one sign); link 1's l1 |u1| is smaller.

    Args:
        arm: the arm (its link lengths).

    Returns:
        The bound [cm/rad]: a joint-linear step of length s [rad] moves no point of either
        link more than s times this.
    """
    l1, l2 = arm.link_lengths
    return math.hypot(l1 + l2, l2)


def _meets(c: FloatArray, margin_cm: float) -> NDArray[np.bool_]:
    """The margin rule at clearances ``c`` [cm]; below a margin of 0 only ``c >= margin_cm``.

    A negative margin asks for a clearance bound, not for a free motion (it measures a
    motion that may touch or cross an obstacle), so the rule's "c > 0" does not apply there.
    """
    if margin_cm >= 0.0:
        return keeps_margin(c, margin_cm)
    return np.asarray(c >= margin_cm)


def _link_minima(arm: Arm, obstacles: Sequence[Obstacle], q: FloatArray) -> FloatArray:
    """Each link's smallest clearance over the obstacles, shape (N, 2) [cm]."""
    c1, c2 = link_clearance(arm, obstacles, q)
    return np.stack([c1.min(axis=-1), c2.min(axis=-1)], axis=-1)


def certify_joint_path(
    arm: Arm,
    obstacles: Sequence[Obstacle],
    q: FloatArray,
    *,
    margin_cm: float = 0.0,
    tolerance_cm: float = DEFAULT_TOLERANCE_CM,
) -> MotionCertificate:
    """Certify the joint-linear motion through the poses ``q`` against the obstacles.

    Args:
        arm: the arm: link lengths, capsule radius, joint limits.
        obstacles: the scenario's obstacles.
        q: poses in order, shape (N, 2) [rad], N >= 1.
        margin_cm: the clearance the whole motion must keep [cm]: for a margin >= 0, ``ok``
            means free by the margin rule (a clearance > 0 and >= the margin); a negative
            margin asks only that the clearance stay >= it (a bound on a motion that may
            collide).
        tolerance_cm: refine steps until the certified bound is within this of the smallest
            clearance found [cm], so that the reported clearance is the motion's own.

    Returns:
        The certificate; ``ok`` is False if a pose is outside the joint limits, a pose on the
        motion breaks the margin rule (clearance <= 0 or < ``margin_cm``), or a step cannot
        be certified.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2 or q.shape[0] < 1:
        raise ValueError(f"q must have shape (N, 2) with N >= 1; has {q.shape}")
    outside = ~arm.within_limits(q)
    if np.any(outside):
        i = int(np.argmax(outside))
        return MotionCertificate(
            ok=False,
            min_clearance_cm=-np.inf,
            min_sample_clearance_cm=-np.inf,
            margin_cm=margin_cm,
            first_bad_segment=max(i - 1, 0),
            reason=f"pose {i} ({q[i, 0]:.6f}, {q[i, 1]:.6f}) rad is outside the joint limits",
            evaluations=0,
        )
    if not obstacles:
        return MotionCertificate(True, np.inf, np.inf, margin_cm, -1, "", 0)

    c = _link_minima(arm, obstacles, q)
    evaluations = q.shape[0]
    sample_min = float(c.min())
    bad_sample = np.flatnonzero(~_meets(c.min(axis=1), margin_cm))
    if q.shape[0] == 1:
        ok = bad_sample.size == 0
        why = "" if ok else f"pose 0 has a clearance of {sample_min:.4g} cm (margin {margin_cm:g})"
        return MotionCertificate(ok, sample_min, sample_min, margin_cm, -1 if ok else 0, why, 1)

    # Open steps: start pose, step, end clearances (per link) and the index of the step.
    qa, dq = q[:-1], np.diff(q, axis=0)
    ca, cb = c[:-1], c[1:]
    seg = np.arange(q.shape[0] - 1)
    bounds: list[FloatArray] = []
    # Step index -> the smallest clearance found on it, for steps with a pose below the margin.
    bad_steps: dict[int, float] = {}
    for pose in bad_sample.tolist():
        for k in (pose - 1, pose):
            if 0 <= k < q.shape[0] - 1:
                bad_steps[k] = min(bad_steps.get(k, np.inf), float(c[pose].min()))
    uncertified: list[int] = []
    for depth in range(MAX_DEPTH + 1):
        if seg.size == 0:
            break
        d1, d2 = link_displacement_bound(arm, dq)
        lower = np.minimum(
            np.minimum(0.5 * (ca[:, 0] + cb[:, 0] - d1), np.minimum(ca[:, 0], cb[:, 0])),
            np.minimum(0.5 * (ca[:, 1] + cb[:, 1] - d2), np.minimum(ca[:, 1], cb[:, 1])),
        )
        end_min = np.minimum(ca.min(axis=1), cb.min(axis=1))
        settled = _meets(lower, margin_cm) & (lower >= sample_min - tolerance_cm)
        # A step with an end that breaks the margin is refuted already; no need to refine it.
        refuted = ~_meets(end_min, margin_cm)
        done = settled | refuted
        bounds.append(lower[settled])
        if depth == MAX_DEPTH:
            stuck = ~done
            bounds.append(lower[stuck])
            uncertified.extend(int(i) for i in seg[stuck & ~_meets(lower, margin_cm)])
            break
        keep = ~done
        qa, dq, ca, cb, seg = qa[keep], dq[keep], ca[keep], cb[keep], seg[keep]
        if seg.size == 0:
            break
        half = 0.5 * dq
        mid = qa + half
        cm = _link_minima(arm, obstacles, mid)
        evaluations += mid.shape[0]
        sample_min = min(sample_min, float(cm.min()))
        low = cm.min(axis=1)
        broken = ~_meets(low, margin_cm)
        for k, value in zip(seg[broken].tolist(), low[broken].tolist(), strict=True):
            bad_steps[k] = min(bad_steps.get(k, np.inf), value)
        qa = np.concatenate([qa, mid])
        dq = np.concatenate([half, half])
        ca, cb = np.concatenate([ca, cm]), np.concatenate([cm, cb])
        seg = np.concatenate([seg, seg])

    lower_all = np.concatenate(bounds) if bounds else np.array([sample_min])
    lower_bound = min(float(lower_all.min()) if lower_all.size else sample_min, sample_min)
    failing = sorted(set(bad_steps) | set(uncertified))
    if failing:
        i = failing[0]
        if i in bad_steps:
            reason = (
                f"the motion between poses {i} and {i + 1} has a clearance of "
                f"{bad_steps[i]:.4g} cm (margin {margin_cm:g} cm)"
            )
        else:
            reason = (
                f"the motion between poses {i} and {i + 1} could not be certified to keep "
                f"{margin_cm:g} cm clearance after {MAX_DEPTH} halvings"
            )
        return MotionCertificate(
            False,
            lower_bound,
            sample_min,
            margin_cm,
            max(min(i, q.shape[0] - 2), 0),
            reason,
            evaluations,
        )
    return MotionCertificate(True, lower_bound, sample_min, margin_cm, -1, "", evaluations)

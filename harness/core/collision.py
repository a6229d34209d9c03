"""Signed clearance of the arm's two links to every obstacle, and the one rule that calls it free.

**The margin rule.** A pose is free when its clearance ``c`` to every obstacle (the distance
from either link's capsule to the obstacle, negative where they overlap) satisfies
``c > 0`` and ``c >= margin``, written once in :func:`keeps_margin`:

- touching (``c == 0``) is a collision, whatever the margin;
- with a positive margin, a pose exactly at the margin (``c == margin``) is free.

With the default margin of 0 this is the workspace analysis's rule (a point collides where
its clearance is <= 0). Every "collision-free" in planar2r is this function: the numpy
classifier (:func:`harness.core.workspace.classify_points`), the path check, the motion
certificate (:mod:`harness.core.certificate`), and the compiled checker
(:mod:`harness.core.checker`), which compiles this very function with numba.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import overload

import numpy as np
from numpy.typing import NDArray

from harness.core.geometry import Obstacle
from harness.core.kinematics import Arm, forward_kinematics

__all__ = ["clearance", "keeps_margin", "link_clearance"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@overload
def keeps_margin(clearance_cm: float, margin_cm: float) -> bool: ...
@overload
def keeps_margin(clearance_cm: FloatArray, margin_cm: float) -> BoolArray: ...
def keeps_margin(clearance_cm: float | FloatArray, margin_cm: float) -> bool | BoolArray:
    """Whether a clearance is free under the margin rule (module doc): ``c > 0 and c >= m``.

    Plain arithmetic on purpose: numpy applies it to arrays, and :mod:`harness.core.checker`
    compiles it for single floats. NaN (no pose) is never free; ``inf`` (no obstacle) is.

    Args:
        clearance_cm: signed clearance of the arm to the obstacles, a float or an array [cm].
        margin_cm: the clearance a free pose must keep [cm], >= 0.

    Returns:
        A bool for a float, else a boolean array of the clearance's shape.
    """
    return (clearance_cm > 0.0) & (clearance_cm >= margin_cm)


def link_clearance(
    arm: Arm, obstacles: Sequence[Obstacle], q: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Signed clearance of each link's capsule to each obstacle.

    A link is the segment between its joints thickened by ``arm.link_radius``; the clearance
    is the distance from that capsule to the obstacle, negative when they overlap.

    Args:
        arm: the arm.
        obstacles: the obstacles, M of them.
        q: joint poses, shape (N, 2) [rad] (any leading shape works).

    Returns:
        (link1, link2): clearances of link 1 (shoulder-elbow) and link 2 (elbow-tip),
        each shape (N, M) [cm].
    """
    q = np.asarray(q, dtype=float)
    elbow, tip = forward_kinematics(arm, q)
    base = np.zeros_like(elbow)
    lead = q.shape[:-1]
    link1 = np.empty((*lead, len(obstacles)))
    link2 = np.empty((*lead, len(obstacles)))
    for j, obstacle in enumerate(obstacles):
        link1[..., j] = obstacle.segment_clearance(base, elbow) - arm.link_radius
        link2[..., j] = obstacle.segment_clearance(elbow, tip) - arm.link_radius
    return link1, link2


def clearance(arm: Arm, obstacles: Sequence[Obstacle], q: FloatArray) -> FloatArray:
    """Signed clearance of the whole arm to each obstacle, the smaller of the two links.

    Args:
        arm: the arm.
        obstacles: the obstacles, M of them.
        q: joint poses, shape (N, 2) [rad].

    Returns:
        Clearances, shape (N, M) [cm]; negative where a link overlaps the obstacle.
    """
    link1, link2 = link_clearance(arm, obstacles, q)
    return np.minimum(link1, link2)

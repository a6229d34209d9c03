"""Signed clearance of the arm's two links to every obstacle, vectorised over poses."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from harness.core.geometry import Obstacle
from harness.core.kinematics import Arm, forward_kinematics

__all__ = ["clearance", "link_clearance"]

FloatArray = NDArray[np.float64]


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

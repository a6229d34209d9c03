"""The one check every planned path passes: endpoints, forward kinematics, free space."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from harness.core.collision import clearance, keeps_margin
from harness.core.kinematics import forward_kinematics
from harness.core.workspace import PointClass, classify_points
from planners.errors import PathRejected, PlanningError
from planners.path import PathCheck, SampledPath

if TYPE_CHECKING:
    from harness.core.scenario import Scenario

FloatArray = NDArray[np.float64]


ENDPOINT_TOLERANCE_CM = 1e-6


FK_TOLERANCE_CM = 1e-6


def _check_endpoints(scenario: Scenario, planner: str, xy: FloatArray) -> None:
    for label, idx, target in (("start", 0, scenario.start), ("goal", -1, scenario.goal)):
        gap = float(np.hypot(*(xy[idx] - np.asarray(target))))
        if gap > ENDPOINT_TOLERANCE_CM:
            raise PlanningError(
                f"planner {planner!r}: the path's {'first' if idx == 0 else 'last'} sample "
                f"({xy[idx][0]:.4f}, {xy[idx][1]:.4f}) cm misses the scenario's {label} "
                f"{tuple(target)} by {gap:.4g} cm"
            )


def _check_joint_path(scenario: Scenario, planner: str, path: SampledPath) -> PathCheck:
    arm, q = scenario.arm, np.asarray(path.q, dtype=float)
    _, tip = forward_kinematics(arm, q)
    off = np.hypot(*(tip - path.xy).T)
    if off.size and float(off.max()) > FK_TOLERANCE_CM:
        i = int(np.argmax(off))
        raise PlanningError(
            f"planner {planner!r}: sample {i}'s tip ({path.xy[i][0]:.4f}, {path.xy[i][1]:.4f}) "
            f"cm is not the forward kinematics of its joint angles (off by {off[i]:.3g} cm)"
        )
    outside = np.flatnonzero(~arm.within_limits(q))
    if outside.size:
        i = int(outside[0])
        raise PathRejected(planner, i, path.xy[i], PointClass.JOINT_LIMITS, -1)
    m = len(scenario.obstacles)
    if not m:
        return PathCheck(q=q, min_clearance_cm=math.inf, clearance_by_obstacle_cm=np.zeros(0))
    c = clearance(arm, scenario.obstacles, q)
    worst = np.argmin(c, axis=1)
    hit = np.flatnonzero(~keeps_margin(c[np.arange(len(q)), worst], 0.0))
    if hit.size:
        i = int(hit[0])
        raise PathRejected(planner, i, path.xy[i], PointClass.COLLISION, int(worst[i]))
    return PathCheck(q=q, min_clearance_cm=float(c.min()), clearance_by_obstacle_cm=c.min(axis=0))


def check_path(scenario: Scenario, planner: str, path: SampledPath) -> PathCheck:
    """Check every sample of a path the way the workspace analysis classifies a point.

    The path must start at the scenario's start and end at its goal, and each sample must be
    acceptable: reachable on the arm's IK branch (or, for a path with joint angles ``q``, the
    forward kinematics of ``q``), inside the joint limits, and with both links clear of every
    obstacle.

    Raises:
        PathRejected: naming the first offending sample and, for a collision, the obstacle.
        PlanningError: the path does not start at the start or end at the goal.
    """
    xy = path.xy
    _check_endpoints(scenario, planner, xy)
    if path.q is not None:
        return _check_joint_path(scenario, planner, path)
    found = classify_points(scenario, xy)
    bad = np.flatnonzero(found.classes != PointClass.ACCEPTABLE)
    if bad.size:
        i = int(bad[0])
        raise PathRejected(
            planner, i, xy[i], PointClass(int(found.classes[i])), int(found.obstacle[i])
        )
    m = found.clearance.shape[1]
    return PathCheck(
        q=found.q,
        min_clearance_cm=float(found.min_clearance.min()),
        clearance_by_obstacle_cm=found.clearance.min(axis=0) if m else np.zeros(0),
    )

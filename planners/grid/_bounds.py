"""Bounds on the grid planners' options, read from a planner table: every grid fits in memory.

A grid spacing is bounded below by the grid it makes over the scenario: at most
:data:`harness.core.workspace.MAX_GRID_POINTS` nodes, the bound ``harness analyse`` keeps (tip
space: over the workspace rectangle; joint space: over the joint-limit box). Tables read
without a scenario (a planner built from defaults) are bounded by the default workspace and
by a full turn of each joint.
"""

from __future__ import annotations

import math

from harness.core.fields import MAX_SAMPLES, Fields
from harness.core.scenario import Scenario, WorkspaceBounds
from harness.core.workspace import MAX_GRID_POINTS
from planners import PlannerFields

__all__ = [
    "MAX_RESOLUTION_CM",
    "MAX_RESOLUTION_RAD",
    "MAX_SAFETY_CM",
    "MIN_SAMPLE_STEP_CM",
    "MIN_SAMPLE_STEP_RAD",
    "axis_size",
    "read_joint_resolution",
    "read_safety",
    "read_sample_step_cm",
    "read_sample_step_rad",
    "read_tip_resolution",
]

#: Coarsest tip grid [cm]: a fifth of the paper's shortest link; coarser sees no obstacle.
MAX_RESOLUTION_CM = 10.0
#: Coarsest joint grid [rad] (about 29 degrees).
MAX_RESOLUTION_RAD = 0.5
#: Largest extra clearance [cm]: half the paper's 20 cm link; more leaves no free space.
MAX_SAFETY_CM = 10.0
#: Finest output spacing: MAX_SAMPLES samples along a 10 m tip path [cm], along ten
#: turns of a joint [rad].
MIN_SAMPLE_STEP_CM = 1000.0 / MAX_SAMPLES
MIN_SAMPLE_STEP_RAD = 20.0 * math.pi / MAX_SAMPLES


def _nodes(lo: float, hi: float, step: float) -> int:
    """Nodes of a grid axis of spacing ``step`` over [lo, hi], both ends included."""
    return math.floor((hi - lo) / step + 1e-9) + 1


def axis_size(lo: float, hi: float, step: float) -> int:
    """Nodes of a joint-grid axis of spacing ``step`` [rad] over [lo, hi] [rad]; a range of a
    full turn or more wraps round."""
    if hi - lo >= 2.0 * math.pi - 1e-12:
        return max(round(2.0 * math.pi / step), 3)
    return _nodes(lo, hi, step)


def _scenario(fields: Fields) -> Scenario | None:
    return fields.scenario if isinstance(fields, PlannerFields) else None


def _too_many(fields: Fields, key: str, value: float, nodes: int, over: str) -> None:
    if nodes > MAX_GRID_POINTS:
        fields.fail(
            key,
            f"gives a grid of {nodes:,} nodes over the {over}; at most {MAX_GRID_POINTS:,} "
            "are searched: give a coarser spacing",
            value,
        )


def read_tip_resolution(fields: Fields, key: str, default: float) -> float:
    """A tip-grid spacing [cm]: > 0, at most :data:`MAX_RESOLUTION_CM`, and a grid over the
    workspace rectangle of at most :data:`MAX_GRID_POINTS` nodes (counted as
    :meth:`planners.grid._freespace.Grid.build` lays it out)."""
    res = fields.number(key, default, positive=True, maximum=MAX_RESOLUTION_CM)
    scenario = _scenario(fields)
    ws = scenario.workspace if scenario is not None else WorkspaceBounds()
    (x0, x1), (y0, y1) = ws.x_range, ws.y_range
    nodes = _nodes(x0, x1, res) * _nodes(y0, y1, res)
    _too_many(fields, key, res, nodes, f"{x1 - x0:g} x {y1 - y0:g} cm workspace")
    return res


def read_joint_resolution(fields: Fields, key: str, default: float) -> float:
    """A joint-grid spacing [rad]: > 0, at most :data:`MAX_RESOLUTION_RAD`, and a grid over
    the joint-limit box of at most :data:`MAX_GRID_POINTS` nodes."""
    res = fields.number(key, default, positive=True, maximum=MAX_RESOLUTION_RAD)
    scenario = _scenario(fields)
    turn = (0.0, 2.0 * math.pi)
    (s0, s1), (e0, e1) = (
        (scenario.arm.shoulder_limits, scenario.arm.elbow_limits) if scenario else (turn, turn)
    )
    nodes = axis_size(s0, s1, res) * axis_size(e0, e1, res)
    _too_many(fields, key, res, nodes, "joint-limit box")
    return res


def read_safety(fields: Fields, default: float) -> float:
    """``safety_cm``: clearance kept on top of the scenario's margin [cm], in [0, MAX_SAFETY_CM]."""
    safety = fields.number("safety_cm", default, maximum=MAX_SAFETY_CM)
    if safety < 0.0:
        fields.fail("safety_cm", "must be >= 0 [cm]", safety)
    return safety


def read_sample_step_cm(fields: Fields, default: float) -> float:
    """``sample_step_cm``: output sample spacing [cm], in [MIN_SAMPLE_STEP_CM,
    MAX_RESOLUTION_CM]."""
    return fields.number(
        "sample_step_cm", default, minimum=MIN_SAMPLE_STEP_CM, maximum=MAX_RESOLUTION_CM
    )


def read_sample_step_rad(fields: Fields, default: float) -> float:
    """``sample_step_rad``: output spacing per joint [rad], in [MIN_SAMPLE_STEP_RAD,
    MAX_RESOLUTION_RAD]."""
    return fields.number(
        "sample_step_rad", default, minimum=MIN_SAMPLE_STEP_RAD, maximum=MAX_RESOLUTION_RAD
    )

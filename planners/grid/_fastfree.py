"""A compiled (numba) test of tip points against the free region: the numpy classifier, fused.

:func:`harness.workspace.classify_points` costs about half a millisecond per call before the
first point; the grid planners call it in many small batches (bisections, segment checks), so
this kernel does the same arithmetic per point in one compiled loop. It applies the same rules
in the same order (reach, inner zone, IK branch, joint limits, link clearance) and
``tests/planners/grid/test_freespace.py`` checks it against the numpy path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from harness.geometry import Circle, ConvexPolygon, Rectangle
from harness.kinematics import Elbow
from harness.scenario import Scenario

__all__ = ["CompiledScene", "compile_scene"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CompiledScene:
    """A scenario flattened into arrays for the kernel.

    Attributes:
        arm: l1, l2, IK sign (+1 elbow-up), link radius, shoulder lo/hi, elbow lo/hi, shape (8,).
        box: workspace x0, x1, y0, y1 [cm], shape (4,).
        circles: centre x, y and radius of each disc, shape (C, 3) [cm].
        vertices: every polygon's vertices one after another, shape (V, 2) [cm].
        starts: where each polygon's vertices begin in ``vertices``, with the end, shape (P + 1,).
    """

    arm: FloatArray
    box: FloatArray
    circles: FloatArray
    vertices: FloatArray
    starts: NDArray[np.int64]

    def free(self, xy: FloatArray, margin_cm: float) -> NDArray[np.bool_]:
        """Whether each tip point of shape (N, 2) [cm] is free with ``margin_cm`` of clearance."""
        xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
        return _free(xy, self.arm, self.box, self.circles, self.vertices, self.starts, margin_cm)


def compile_scene(scenario: Scenario) -> CompiledScene | None:
    """Flatten the scenario for the kernel; None when an obstacle shape is not one it knows."""
    arm = scenario.arm
    circles, polys = [], []
    for ob in scenario.obstacles:
        if isinstance(ob, Circle):
            circles.append((ob.center[0], ob.center[1], ob.radius))
        elif isinstance(ob, Rectangle):
            polys.append(np.asarray(ob.polygon.vertices, dtype=float))
        elif isinstance(ob, ConvexPolygon):
            polys.append(np.asarray(ob.vertices, dtype=float))
        else:
            return None
    sign = 1.0 if arm.elbow is Elbow.UP else -1.0
    counts = [len(p) for p in polys]
    return CompiledScene(
        arm=np.array(
            [
                *arm.link_lengths,
                sign,
                arm.link_radius,
                *arm.shoulder_limits,
                *arm.elbow_limits,
            ]
        ),
        box=np.array([*scenario.workspace.x_range, *scenario.workspace.y_range]),
        circles=np.asarray(circles, dtype=float).reshape(-1, 3),
        vertices=np.concatenate(polys) if polys else np.zeros((0, 2)),
        starts=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
    )


@numba.njit(cache=True, inline="always")
def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    abx, aby = bx - ax, by - ay
    apx, apy = px - ax, py - ay
    denom = abx * abx + aby * aby
    t = (apx * abx + apy * aby) / denom if denom > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return math.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True, inline="always")
def _cross(ux: float, uy: float, vx: float, vy: float) -> float:
    return ux * vy - uy * vx


@numba.njit(cache=True)
def _segment_polygon_gap(
    ax: float, ay: float, bx: float, by: float, v: FloatArray, lo: int, hi: int
) -> float:
    """Distance from segment ab to a simple polygon; -1 when they overlap."""
    inside_a = False
    inside_b = False
    best = math.inf
    n = hi - lo
    for k in range(n):
        cx, cy = v[lo + k, 0], v[lo + k, 1]
        dx, dy = v[lo + (k + 1) % n, 0], v[lo + (k + 1) % n, 1]
        # Crossing-number parity of each end point.
        if (cy > ay) != (dy > ay) and ax < cx + (ay - cy) * (dx - cx) / (dy - cy):
            inside_a = not inside_a
        if (cy > by) != (dy > by) and bx < cx + (by - cy) * (dx - cx) / (dy - cy):
            inside_b = not inside_b
        d1 = _cross(bx - ax, by - ay, cx - ax, cy - ay)
        d2 = _cross(bx - ax, by - ay, dx - ax, dy - ay)
        d3 = _cross(dx - cx, dy - cy, ax - cx, ay - cy)
        d4 = _cross(dx - cx, dy - cy, bx - cx, by - cy)
        if d1 * d2 < 0.0 and d3 * d4 < 0.0:
            return -1.0
        e = min(
            min(_point_segment(ax, ay, cx, cy, dx, dy), _point_segment(bx, by, cx, cy, dx, dy)),
            min(_point_segment(cx, cy, ax, ay, bx, by), _point_segment(dx, dy, ax, ay, bx, by)),
        )
        best = min(best, e)
    if inside_a or inside_b:
        return -1.0
    return best


@numba.njit(cache=True)
def _free(
    xy: FloatArray,
    arm: FloatArray,
    box: FloatArray,
    circles: FloatArray,
    vertices: FloatArray,
    starts: NDArray[np.int64],
    margin: float,
) -> NDArray[np.bool_]:
    l1, l2, sign, radius = arm[0], arm[1], arm[2], arm[3]
    reach, inner = l1 + l2, abs(l1 - l2)
    n = xy.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    strict = margin <= 0.0
    for i in range(n):
        x, y = xy[i, 0], xy[i, 1]
        if x < box[0] or x > box[1] or y < box[2] or y > box[3]:
            continue
        r = math.sqrt(x * x + y * y)
        if r > reach + 1e-9 or r < inner - 1e-9:
            continue
        cos_alpha = (l1 * l1 + l2 * l2 - (x * x + y * y)) / (2.0 * l1 * l2)
        alpha = math.acos(min(max(cos_alpha, -1.0), 1.0))
        t2 = sign * (alpha - math.pi)
        t1 = math.atan2(y, x) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
        if t1 < arm[4] or t1 > arm[5] or t2 < arm[6] or t2 > arm[7]:
            continue
        ex, ey = l1 * math.cos(t1), l1 * math.sin(t1)
        tx, ty = ex + l2 * math.cos(t1 + t2), ey + l2 * math.sin(t1 + t2)
        ok = True
        for j in range(circles.shape[0]):
            cx, cy, cr = circles[j, 0], circles[j, 1], circles[j, 2]
            c = min(
                _point_segment(cx, cy, 0.0, 0.0, ex, ey), _point_segment(cx, cy, ex, ey, tx, ty)
            )
            c = c - cr - radius
            if (strict and c <= 0.0) or (not strict and c < margin):
                ok = False
                break
        if ok:
            for p in range(starts.shape[0] - 1):
                g1 = _segment_polygon_gap(0.0, 0.0, ex, ey, vertices, starts[p], starts[p + 1])
                g2 = _segment_polygon_gap(ex, ey, tx, ty, vertices, starts[p], starts[p + 1])
                if g1 < 0.0 or g2 < 0.0:
                    ok = False
                    break
                c = min(g1, g2) - radius
                if (strict and c <= 0.0) or (not strict and c < margin):
                    ok = False
                    break
        out[i] = ok
    return out

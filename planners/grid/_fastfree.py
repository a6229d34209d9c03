"""A compiled (numba) test of tip points against the free region: the numpy classifier, fused.

:func:`harness.core.workspace.classify_points` costs about half a millisecond per call before the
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

from harness.core.geometry import Circle, ConvexPolygon, Rectangle
from harness.core.kinematics import Elbow
from harness.core.scenario import Scenario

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

    def segments_free(
        self, a: FloatArray, b: FloatArray, step_cm: float, margin_cm: float
    ) -> tuple[NDArray[np.bool_], int]:
        """Whether each segment a[i]-b[i] (shape (K, 2) [cm]) is free at samples at most
        ``step_cm`` apart, each segment stopping at its first blocked sample; and the number
        of points tested."""
        a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)
        b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 2)
        ok, tested = _segments_free(
            a, b, step_cm, self.arm, self.box, self.circles, self.vertices, self.starts, margin_cm
        )
        return ok, int(tested)

    def bisect(
        self,
        base: FloatArray,
        direction: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        iterations: int,
        margin_cm: float,
    ) -> FloatArray:
        """Per ray base[i] + d * direction[i], bisect d in [lo[i], hi[i]] (lo blocked, hi free)
        ``iterations`` times; returns the free end of each final bracket, shape (K,)."""
        return _bisect(
            np.ascontiguousarray(base, dtype=np.float64),
            np.ascontiguousarray(direction, dtype=np.float64),
            np.ascontiguousarray(lo, dtype=np.float64),
            np.ascontiguousarray(hi, dtype=np.float64),
            iterations,
            self.arm,
            self.box,
            self.circles,
            self.vertices,
            self.starts,
            margin_cm,
        )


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
def _point_free(
    x: float,
    y: float,
    arm: FloatArray,
    box: FloatArray,
    circles: FloatArray,
    vertices: FloatArray,
    starts: NDArray[np.int64],
    margin: float,
) -> bool:
    """The free rule at one tip point, in the order of ``classify_points``."""
    l1, l2, sign, radius = arm[0], arm[1], arm[2], arm[3]
    if x < box[0] or x > box[1] or y < box[2] or y > box[3]:
        return False
    r = math.sqrt(x * x + y * y)
    if r > l1 + l2 + 1e-9 or r < abs(l1 - l2) - 1e-9:
        return False
    c = min(max((l1 * l1 + l2 * l2 - (x * x + y * y)) / (2.0 * l1 * l2), -1.0), 1.0)
    t2 = sign * (math.acos(c) - math.pi)
    # cos(t2) = -c and sin(t2) = -sign sqrt(1 - c^2): psi without two more trig calls.
    t1 = math.atan2(y, x) - math.atan2(-sign * l2 * math.sqrt(1.0 - c * c), l1 - l2 * c)
    if t1 < arm[4] or t1 > arm[5] or t2 < arm[6] or t2 > arm[7]:
        return False
    ex, ey = l1 * math.cos(t1), l1 * math.sin(t1)
    tx, ty = x, y  # the tip is the point itself (FK of the IK, to rounding)
    strict = margin <= 0.0
    for j in range(circles.shape[0]):
        cx, cy, cr = circles[j, 0], circles[j, 1], circles[j, 2]
        gap = min(_point_segment(cx, cy, 0.0, 0.0, ex, ey), _point_segment(cx, cy, ex, ey, tx, ty))
        gap = gap - cr - radius
        if (strict and gap <= 0.0) or (not strict and gap < margin):
            return False
    for p in range(starts.shape[0] - 1):
        g1 = _segment_polygon_gap(0.0, 0.0, ex, ey, vertices, starts[p], starts[p + 1])
        g2 = _segment_polygon_gap(ex, ey, tx, ty, vertices, starts[p], starts[p + 1])
        if g1 < 0.0 or g2 < 0.0:
            return False
        gap = min(g1, g2) - radius
        if (strict and gap <= 0.0) or (not strict and gap < margin):
            return False
    return True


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
    out = np.zeros(xy.shape[0], dtype=np.bool_)
    for i in range(xy.shape[0]):
        out[i] = _point_free(xy[i, 0], xy[i, 1], arm, box, circles, vertices, starts, margin)
    return out


@numba.njit(cache=True)
def _segments_free(
    a: FloatArray,
    b: FloatArray,
    step: float,
    arm: FloatArray,
    box: FloatArray,
    circles: FloatArray,
    vertices: FloatArray,
    starts: NDArray[np.int64],
    margin: float,
) -> tuple[NDArray[np.bool_], int]:
    out = np.zeros(a.shape[0], dtype=np.bool_)
    tested = 0
    for i in range(a.shape[0]):
        dx, dy = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1]
        n = max(math.ceil(math.sqrt(dx * dx + dy * dy) / step), 1)
        ok = True
        for k in range(n + 1):
            f = k / n
            tested += 1
            if not _point_free(
                a[i, 0] + f * dx, a[i, 1] + f * dy, arm, box, circles, vertices, starts, margin
            ):
                ok = False
                break
        out[i] = ok
    return out, tested


@numba.njit(cache=True)
def _bisect(
    base: FloatArray,
    direction: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    iterations: int,
    arm: FloatArray,
    box: FloatArray,
    circles: FloatArray,
    vertices: FloatArray,
    starts: NDArray[np.int64],
    margin: float,
) -> FloatArray:
    out = hi.copy()
    for i in range(base.shape[0]):
        a, b = lo[i], hi[i]
        for _ in range(iterations):
            mid = 0.5 * (a + b)
            x = base[i, 0] + mid * direction[i, 0]
            y = base[i, 1] + mid * direction[i, 1]
            if _point_free(x, y, arm, box, circles, vertices, starts, margin):
                b = mid
            else:
                a = mid
        out[i] = b
    return out

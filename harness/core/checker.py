"""Compiled (numba) pose validity and clearance of the arm's link capsules; equals the numpy path.

The numpy reference is :func:`harness.core.collision.link_clearance` for joint poses and
:func:`harness.core.workspace.classify_points` for tip positions. The kernels here repeat the same
formulas, in the same order, one pose at a time, so that a sampling planner can call them
from a per-state callback (about half a microsecond each) and a batch runs without temporary
arrays. Compiled code is cached on disk (``cache=True``), so only the first run after an
edit compiles.

The scenario is packed once into two float arrays that the kernels read:

- ``arm_row`` (9,): l1, l2 [cm], link radius [cm], shoulder lower, upper [rad], elbow lower,
  upper [rad], IK branch sign (+1 elbow-up, -1 elbow-down), required clearance [cm];
- ``obstacle_table`` (M, 5 + 6 V): per obstacle, in the scenario's order: kind (0 disc,
  1 convex polygon), vertex count n, a disc's centre x, y and radius [cm] (for a polygon the
  disc that bounds it, which lets the validity test skip far polygons), then per vertex
  x, y [cm], the outward unit normal of the edge from it to the next, and the polygon's
  smallest and largest projection on that normal [cm]. Rectangles become their polygon.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np
from numpy.typing import NDArray

from harness.core.geometry import Circle, ConvexPolygon, Obstacle, Rectangle
from harness.core.kinematics import Arm, Elbow
from harness.core.workspace import PointClass

if TYPE_CHECKING:
    from harness.core.scenario import Scenario

__all__ = [
    "FastChecker",
    "joint_clearance",
    "joint_valid",
    "tip_valid",
]

FloatArray = NDArray[np.float64]

_KIND_DISC = 0.0
_KIND_POLYGON = 1.0
_HEADER = 5  # kind, n, cx, cy, r
_PER_VERTEX = 6  # x, y, nx, ny, proj_min, proj_max
_REACH_TOL_CM = 1e-9  # the tolerance classify_points gives points on the rim

_OUT_OF_REACH = int(PointClass.OUT_OF_REACH)
_INNER_ZONE = int(PointClass.INNER_ZONE)
_JOINT_LIMITS = int(PointClass.JOINT_LIMITS)
_COLLISION = int(PointClass.COLLISION)

_jit = numba.njit(cache=True, nogil=True)
# The batch validity kernels split their poses over the CPU cores.
_jit_parallel = numba.njit(cache=True, nogil=True, parallel=True)


@_jit
def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    abx, aby = bx - ax, by - ay
    apx, apy = px - ax, py - ay
    denom = abx * abx + aby * aby
    t = (apx * abx + apy * aby) / (denom if denom > 0.0 else 1.0)
    t = min(max(t, 0.0), 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return math.sqrt(dx * dx + dy * dy)


@_jit
def _segment_segment(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float
) -> float:
    ends = min(
        min(_point_segment(ax, ay, cx, cy, dx, dy), _point_segment(bx, by, cx, cy, dx, dy)),
        min(_point_segment(cx, cy, ax, ay, bx, by), _point_segment(dx, dy, ax, ay, bx, by)),
    )
    d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    if d1 * d2 < 0.0 and d3 * d4 < 0.0:
        return 0.0
    return ends


@_jit
def _polygon_segment(row: FloatArray, ax: float, ay: float, bx: float, by: float) -> float:
    """Signed distance of segment ab to the polygon in ``row`` (ConvexPolygon's formulas)."""
    n = int(row[1])
    edge_dist = np.inf
    over_poly = np.inf
    vmin = np.inf
    vmax = -np.inf
    abx, aby = bx - ax, by - ay
    norm = math.sqrt(aby * aby + abx * abx)
    snx, sny = -aby / norm, abx / norm
    s0 = ax * snx + ay * sny
    for i in range(n):
        k = _HEADER + _PER_VERTEX * i
        j = _HEADER + _PER_VERTEX * ((i + 1) % n)
        vx, vy = row[k], row[k + 1]
        edge_dist = min(edge_dist, _segment_segment(ax, ay, bx, by, vx, vy, row[j], row[j + 1]))
        nx, ny, pmin, pmax = row[k + 2], row[k + 3], row[k + 4], row[k + 5]
        sa = ax * nx + ay * ny
        sb = bx * nx + by * ny
        over_poly = min(over_poly, min(max(sa, sb) - pmin, pmax - min(sa, sb)))
        vp = snx * vx + sny * vy
        vmin = min(vmin, vp)
        vmax = max(vmax, vp)
    depth = min(over_poly, min(s0 - vmin, vmax - s0))
    return -depth if depth > 0.0 else edge_dist


@_jit
def _segment_clearance(row: FloatArray, ax: float, ay: float, bx: float, by: float) -> float:
    if row[0] == _KIND_DISC:
        return _point_segment(row[2], row[3], ax, ay, bx, by) - row[4]
    return _polygon_segment(row, ax, ay, bx, by)


@_jit
def _fk(q1: float, q2: float, arm: FloatArray) -> tuple[float, float, float, float]:
    ex, ey = arm[0] * math.cos(q1), arm[0] * math.sin(q1)
    t12 = q1 + q2
    return ex, ey, ex + arm[1] * math.cos(t12), ey + arm[1] * math.sin(t12)


@_jit
def _within_limits(q1: float, q2: float, arm: FloatArray) -> bool:
    return arm[3] <= q1 <= arm[4] and arm[5] <= q2 <= arm[6]


@_jit
def joint_clearance(q1: float, q2: float, arm: FloatArray, obstacles: FloatArray) -> float:
    """Smallest clearance [cm] of either link to any obstacle at (q1, q2) [rad]; inf if none."""
    ex, ey, tx, ty = _fk(q1, q2, arm)
    best = np.inf
    for m in range(obstacles.shape[0]):
        row = obstacles[m]
        best = min(best, _segment_clearance(row, 0.0, 0.0, ex, ey) - arm[2])
        best = min(best, _segment_clearance(row, ex, ey, tx, ty) - arm[2])
    return best


@_jit
def _clear_above(q1: float, q2: float, arm: FloatArray, obstacles: FloatArray) -> bool:
    """Whether both links keep more than the required clearance to every obstacle (early exit)."""
    ex, ey, tx, ty = _fk(q1, q2, arm)
    need = arm[8] + arm[2]
    for m in range(obstacles.shape[0]):
        row = obstacles[m]
        for ax, ay, bx, by in ((0.0, 0.0, ex, ey), (ex, ey, tx, ty)):
            bound = _point_segment(row[2], row[3], ax, ay, bx, by) - row[4]
            if row[0] == _KIND_DISC:
                if bound <= need:
                    return False
            elif bound <= need and _polygon_segment(row, ax, ay, bx, by) <= need:
                return False
    return True


@_jit
def joint_valid(q1: float, q2: float, arm: FloatArray, obstacles: FloatArray) -> bool:
    """Whether joint pose (q1, q2) [rad] is inside the limits and clear of every obstacle."""
    return _within_limits(q1, q2, arm) and _clear_above(q1, q2, arm, obstacles)


@_jit
def _ik(x: float, y: float, arm: FloatArray) -> tuple[float, float]:
    l1, l2 = arm[0], arm[1]
    r2 = x * x + y * y
    cos_alpha = (l1 * l1 + l2 * l2 - r2) / (2.0 * l1 * l2)
    alpha = math.acos(min(max(cos_alpha, -1.0), 1.0))
    theta2 = arm[7] * (alpha - math.pi)
    psi = math.atan2(l2 * math.sin(theta2), l1 + l2 * math.cos(theta2))
    return math.atan2(y, x) - psi, theta2


@_jit
def _tip_class(x: float, y: float, arm: FloatArray) -> tuple[int, float, float]:
    """PointClass before the collision check, and the IK pose (q1, q2) [rad]."""
    r = math.hypot(x, y)
    if r > arm[0] + arm[1] + _REACH_TOL_CM:
        return _OUT_OF_REACH, np.nan, np.nan
    if r < abs(arm[0] - arm[1]) - _REACH_TOL_CM:
        return _INNER_ZONE, np.nan, np.nan
    q1, q2 = _ik(x, y, arm)
    if not _within_limits(q1, q2, arm):
        return _JOINT_LIMITS, q1, q2
    return 0, q1, q2


@_jit
def tip_valid(x: float, y: float, arm: FloatArray, obstacles: FloatArray) -> bool:
    """Whether tip position (x, y) [cm] is acceptable on the arm's IK branch (classify_points)."""
    cls, q1, q2 = _tip_class(x, y, arm)
    return cls == 0 and _clear_above(q1, q2, arm, obstacles)


@_jit_parallel
def _joint_valid_batch(q: FloatArray, arm: FloatArray, obstacles: FloatArray) -> NDArray[np.bool_]:
    out = np.empty(q.shape[0], dtype=np.bool_)
    for i in numba.prange(q.shape[0]):
        out[i] = joint_valid(q[i, 0], q[i, 1], arm, obstacles)
    return out


@_jit_parallel
def _tip_valid_batch(xy: FloatArray, arm: FloatArray, obstacles: FloatArray) -> NDArray[np.bool_]:
    out = np.empty(xy.shape[0], dtype=np.bool_)
    for i in numba.prange(xy.shape[0]):
        out[i] = tip_valid(xy[i, 0], xy[i, 1], arm, obstacles)
    return out


@_jit
def _joint_clearance_batch(q: FloatArray, arm: FloatArray, obstacles: FloatArray) -> FloatArray:
    out = np.empty(q.shape[0])
    for i in range(q.shape[0]):
        out[i] = joint_clearance(q[i, 0], q[i, 1], arm, obstacles)
    return out


@_jit
def _link_clearance_batch(
    q: FloatArray, arm: FloatArray, obstacles: FloatArray
) -> tuple[FloatArray, FloatArray]:
    n, m = q.shape[0], obstacles.shape[0]
    link1 = np.empty((n, m))
    link2 = np.empty((n, m))
    for i in range(n):
        ex, ey, tx, ty = _fk(q[i, 0], q[i, 1], arm)
        for j in range(m):
            link1[i, j] = _segment_clearance(obstacles[j], 0.0, 0.0, ex, ey) - arm[2]
            link2[i, j] = _segment_clearance(obstacles[j], ex, ey, tx, ty) - arm[2]
    return link1, link2


@_jit
def _tip_classify_batch(
    xy: FloatArray, arm: FloatArray, obstacles: FloatArray
) -> tuple[NDArray[np.uint8], FloatArray, FloatArray]:
    n = xy.shape[0]
    classes = np.zeros(n, dtype=np.uint8)
    q = np.full((n, 2), np.nan)
    clear = np.full(n, np.nan)
    for i in range(n):
        cls, q1, q2 = _tip_class(xy[i, 0], xy[i, 1], arm)
        q[i, 0], q[i, 1] = q1, q2
        if cls == 0:
            c = joint_clearance(q1, q2, arm, obstacles)
            clear[i] = c
            if c <= arm[8]:
                cls = _COLLISION
        classes[i] = cls
    return classes, q, clear


def _obstacle_rows(obstacles: Sequence[Obstacle]) -> FloatArray:
    polys: list[ConvexPolygon | None] = []
    for ob in obstacles:
        if isinstance(ob, Circle):
            polys.append(None)
        elif isinstance(ob, Rectangle):
            polys.append(ob.polygon)
        elif isinstance(ob, ConvexPolygon):
            polys.append(ob)
        else:
            raise TypeError(f"fastcheck has no kernel for obstacle shape {ob.shape!r}")
    v_max = max((len(p.vertices) for p in polys if p is not None), default=0)
    table = np.zeros((len(obstacles), _HEADER + _PER_VERTEX * v_max))
    for m, (ob, poly) in enumerate(zip(obstacles, polys, strict=True)):
        if poly is None:
            assert isinstance(ob, Circle)
            table[m, :5] = (_KIND_DISC, 0.0, ob.center[0], ob.center[1], ob.radius)
            continue
        v = np.asarray(poly.vertices, dtype=float)
        e = np.roll(v, -1, axis=0) - v
        normals = np.stack([e[:, 1], -e[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        proj = v @ normals.T  # (V, E), as ConvexPolygon.segment_clearance projects
        per_vertex = np.column_stack([v, normals, proj.min(axis=0), proj.max(axis=0)])
        centre = v.mean(axis=0)
        radius = float(np.max(np.linalg.norm(v - centre, axis=1))) * (1.0 + 1e-9) + 1e-9
        table[m, :5] = (_KIND_POLYGON, len(v), centre[0], centre[1], radius)
        table[m, _HEADER : _HEADER + per_vertex.size] = per_vertex.ravel()
    return table


@dataclass(frozen=True, eq=False)
class FastChecker:
    """One scenario's arm and obstacles, packed for the compiled kernels.

    Attributes:
        arm_row: the arm and the required clearance, shape (9,) (layout in the module doc).
        obstacle_table: the obstacles, shape (M, 5 + 6 V) (layout in the module doc).
    """

    arm_row: FloatArray
    obstacle_table: FloatArray

    @classmethod
    def build(
        cls, arm: Arm, obstacles: Sequence[Obstacle], *, min_clearance_cm: float = 0.0
    ) -> FastChecker:
        """Pack an arm and its obstacles; a pose is valid when its clearance exceeds the margin.

        Args:
            arm: the arm (its IK branch decides tip-space poses).
            obstacles: discs, rectangles and convex polygons.
            min_clearance_cm: the clearance a valid pose must exceed [cm]; 0 is the numpy
                path's rule (collision where clearance <= 0).

        Raises:
            TypeError: an obstacle shape without a kernel.
            ValueError: a negative or non-finite margin.
        """
        if not (math.isfinite(min_clearance_cm) and min_clearance_cm >= 0.0):
            raise ValueError(f"min_clearance_cm must be finite and >= 0 (got {min_clearance_cm!r})")
        sign = 1.0 if arm.elbow is Elbow.UP else -1.0
        row = np.array(
            [
                *arm.link_lengths,
                arm.link_radius,
                *arm.shoulder_limits,
                *arm.elbow_limits,
                sign,
                min_clearance_cm,
            ]
        )
        return cls(row, _obstacle_rows(obstacles))

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, min_clearance_cm: float = 0.0) -> FastChecker:
        """Pack a scenario's arm and obstacles (see :meth:`build`)."""
        return cls.build(scenario.arm, scenario.obstacles, min_clearance_cm=min_clearance_cm)

    def joint_valid(self, q: FloatArray) -> NDArray[np.bool_]:
        """Whether each joint pose, shape (N, 2) [rad], is in the limits and clear; shape (N,)."""
        return _joint_valid_batch(_poses(q), self.arm_row, self.obstacle_table)

    def tip_valid(self, xy: FloatArray) -> NDArray[np.bool_]:
        """Whether each tip position, shape (N, 2) [cm], is acceptable; shape (N,)."""
        return _tip_valid_batch(_poses(xy), self.arm_row, self.obstacle_table)

    def joint_clearance(self, q: FloatArray) -> FloatArray:
        """Smallest clearance over links and obstacles per pose, shape (N,) [cm]; inf if none."""
        return _joint_clearance_batch(_poses(q), self.arm_row, self.obstacle_table)

    def link_clearance(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Per-link, per-obstacle clearance, as :func:`harness.core.collision.link_clearance`.

        Args:
            q: joint poses, shape (N, 2) [rad].

        Returns:
            (link1, link2), each shape (N, M) [cm].
        """
        return _link_clearance_batch(_poses(q), self.arm_row, self.obstacle_table)

    def classify_tips(self, xy: FloatArray) -> tuple[NDArray[np.uint8], FloatArray, FloatArray]:
        """Tip classification as :func:`harness.core.workspace.classify_points` gives it.

        Args:
            xy: tip positions, shape (N, 2) [cm].

        Returns:
            (classes, q, min_clearance): :class:`PointClass` values, shape (N,); IK poses,
            shape (N, 2) [rad], NaN where unreachable; smallest clearance, shape (N,) [cm],
            NaN where the pose does not exist or breaks a limit, inf without obstacles.
        """
        return _tip_classify_batch(_poses(xy), self.arm_row, self.obstacle_table)


def _poses(a: FloatArray) -> FloatArray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"poses must have shape (N, 2) (got {a.shape})")
    return a

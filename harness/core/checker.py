"""The one compiled (numba) collision checker: poses, tip points, segments and rays.

Every planner that checks poses one at a time or in many small batches uses it: the grid
planners' free space (``planners.grid``), their proof of disconnection, OMPL's state validity
callback (``planners.sampling``) and the warm-up (``planners.warmup``). The numpy reference
is :func:`harness.core.collision.link_clearance` for joint poses and
:func:`harness.core.workspace.classify_points` for tip positions; the kernels here compute the
same quantities one pose at a time, without temporary arrays, and the tests compare them
point for point. Compiled code is cached on disk (``cache=True``), so only the first run
after an edit compiles.

**Free** has one meaning, the margin rule of :mod:`harness.core.collision`: a pose is free
when its clearance ``c`` to every obstacle has ``c > 0`` and ``c >= margin``; touching is a
collision, a pose exactly at a positive margin is free. The kernels compile
:func:`harness.core.collision.keeps_margin` itself. (numba's disk cache follows this file
only: after an edit of that rule, clear the cache or touch this file.)

One predicate, :func:`_links_free`, decides whether the two links keep the margin; the pose
tests differ only in what they check first:

- :func:`joint_valid` (joint pose): inside the joint limits;
- :func:`tip_valid` (tip position, ``classify_points``'s "acceptable"): within reach, outside
  the inner zone, and the pose on the arm's IK branch inside the joint limits;
- :func:`tip_free` (tip position, the grid planners' free space): inside the workspace
  rectangle, then as :func:`tip_valid`.

The scenario is packed once into two float arrays that the kernels read:

- ``arm_row`` (13,): l1, l2, link radius [cm], shoulder lower, upper [rad], elbow lower,
  upper [rad], IK branch sign (+1 elbow-up, -1 elbow-down), margin [cm], then the workspace
  rectangle x0, x1, y0, y1 [cm] (infinite when there is none);
- ``obstacle_table`` (M, 5 + 6 V): per obstacle, in the scenario's order: kind (0 disc,
  1 convex polygon), vertex count n, a disc's centre x, y and radius [cm] (for a polygon the
  disc that bounds it, which lets the free test skip far polygons), then per vertex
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

from harness.core.collision import keeps_margin
from harness.core.geometry import Circle, ConvexPolygon, Obstacle
from harness.core.kinematics import Arm, Elbow
from harness.core.workspace import PointClass

if TYPE_CHECKING:
    from harness.core.scenario import Scenario, WorkspaceBounds

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "FastChecker",
    "joint_clearance",
    "joint_valid",
    "tip_free",
    "tip_valid",
]

_KIND_DISC = 0.0
_KIND_POLYGON = 1.0
_HEADER = 5  # kind, n, cx, cy, r
_PER_VERTEX = 6  # x, y, nx, ny, proj_min, proj_max
_REACH_TOL_CM = 1e-9  # the tolerance classify_points gives points on the rim
# Which test a batch applies to each of its poses.
_JOINT, _TIP, _TIP_IN_WORKSPACE = 0, 1, 2
# Poses per task of the parallel batch.
_CHUNK = 4096

_OUT_OF_REACH = int(PointClass.OUT_OF_REACH)
_INNER_ZONE = int(PointClass.INNER_ZONE)
_JOINT_LIMITS = int(PointClass.JOINT_LIMITS)
_COLLISION = int(PointClass.COLLISION)

_jit = numba.njit(cache=True, nogil=True)
# The batch validity kernel splits its poses over the CPU cores.
_jit_parallel = numba.njit(cache=True, nogil=True, parallel=True)
# The small steps of a pose test are inlined into their callers by numba: a call per step
# costs about as much as its arithmetic. (tip_free stays a call in the segment and ray
# kernels: inlining it there saves a few per cent and adds 40 % to their first compilation.)
_jit_inline = numba.njit(cache=True, nogil=True, inline="always")
# The margin rule, compiled from the numpy code's own function.
_keeps_margin = numba.njit(inline="always")(keeps_margin)


@_jit_inline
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
def _segment_clearance(
    obstacles: FloatArray, m: int, ax: float, ay: float, bx: float, by: float
) -> float:
    """Signed distance of segment ab to obstacle ``m`` of the table [cm]."""
    if obstacles[m, 0] == _KIND_DISC:
        return _point_segment(obstacles[m, 2], obstacles[m, 3], ax, ay, bx, by) - obstacles[m, 4]
    return _polygon_segment(obstacles[m], ax, ay, bx, by)


@_jit_inline
def _fk(q1: float, q2: float, arm: FloatArray) -> tuple[float, float, float, float]:
    """Elbow and tip (ex, ey, tx, ty) [cm] of joint pose (q1, q2) [rad]."""
    ex, ey = arm[0] * math.cos(q1), arm[0] * math.sin(q1)
    t12 = q1 + q2
    return ex, ey, ex + arm[1] * math.cos(t12), ey + arm[1] * math.sin(t12)


@_jit_inline
def _ik(x: float, y: float, arm: FloatArray) -> tuple[float, float, float, float]:
    """Pose (q1, q2) [rad] on the arm's IK branch for tip (x, y), and its elbow (ex, ey) [cm].

    :func:`harness.core.kinematics.elbow_up_ik`'s formulas, with cos(q2) = -c and
    sin(q2) = -sign sqrt(1 - c^2) in place of two trig calls.
    """
    l1, l2, sign = arm[0], arm[1], arm[7]
    c = min(max((l1 * l1 + l2 * l2 - (x * x + y * y)) / (2.0 * l1 * l2), -1.0), 1.0)
    q2 = sign * (math.acos(c) - math.pi)
    q1 = math.atan2(y, x) - math.atan2(-sign * l2 * math.sqrt(1.0 - c * c), l1 - l2 * c)
    return q1, q2, l1 * math.cos(q1), l1 * math.sin(q1)


@_jit_inline
def _within_limits(q1: float, q2: float, arm: FloatArray) -> bool:
    return arm[3] <= q1 <= arm[4] and arm[5] <= q2 <= arm[6]


@_jit_inline
def _links_free(
    ex: float, ey: float, tx: float, ty: float, arm: FloatArray, obstacles: FloatArray
) -> bool:
    """Whether both links (base-elbow, elbow-tip) keep the margin to every obstacle.

    The margin rule on each link's clearance, stopping at the first that breaks it; a polygon
    whose bounding disc already keeps the margin is not measured (the rule is monotone in
    the clearance, and the disc's clearance is never larger than the polygon's).
    """
    radius, margin = arm[2], arm[8]
    for m in range(obstacles.shape[0]):
        # Scalars read here, not a row view passed down: this is the innermost loop.
        cx, cy, r = obstacles[m, 2], obstacles[m, 3], obstacles[m, 4]
        polygon = obstacles[m, 0] != _KIND_DISC
        for ax, ay, bx, by in ((0.0, 0.0, ex, ey), (ex, ey, tx, ty)):
            c = _point_segment(cx, cy, ax, ay, bx, by) - r - radius
            if polygon:
                if _keeps_margin(c, margin):
                    continue
                c = _polygon_segment(obstacles[m], ax, ay, bx, by) - radius
            if not _keeps_margin(c, margin):
                return False
    return True


@_jit
def _links_clearance(
    ex: float, ey: float, tx: float, ty: float, arm: FloatArray, obstacles: FloatArray
) -> float:
    """Smallest clearance [cm] of either link to any obstacle; inf if none."""
    best = np.inf
    for m in range(obstacles.shape[0]):
        best = min(best, _segment_clearance(obstacles, m, 0.0, 0.0, ex, ey) - arm[2])
        best = min(best, _segment_clearance(obstacles, m, ex, ey, tx, ty) - arm[2])
    return best


@_jit
def joint_clearance(q1: float, q2: float, arm: FloatArray, obstacles: FloatArray) -> float:
    """Smallest clearance [cm] of either link to any obstacle at (q1, q2) [rad]; inf if none."""
    ex, ey, tx, ty = _fk(q1, q2, arm)
    return _links_clearance(ex, ey, tx, ty, arm, obstacles)


@_jit
def joint_valid(q1: float, q2: float, arm: FloatArray, obstacles: FloatArray) -> bool:
    """Whether joint pose (q1, q2) [rad] is inside the limits and free (module doc)."""
    if not _within_limits(q1, q2, arm):
        return False
    ex, ey, tx, ty = _fk(q1, q2, arm)
    return _links_free(ex, ey, tx, ty, arm, obstacles)


@_jit_inline
def _tip_pose(x: float, y: float, arm: FloatArray) -> tuple[int, float, float, float, float]:
    """PointClass before the collision check, the IK pose (q1, q2) [rad] and its elbow [cm].

    The checks and the order of ``classify_points``: reach, inner zone, joint limits.
    """
    r = math.sqrt(x * x + y * y)
    if r > arm[0] + arm[1] + _REACH_TOL_CM:
        return _OUT_OF_REACH, np.nan, np.nan, np.nan, np.nan
    if r < abs(arm[0] - arm[1]) - _REACH_TOL_CM:
        return _INNER_ZONE, np.nan, np.nan, np.nan, np.nan
    q1, q2, ex, ey = _ik(x, y, arm)
    if not _within_limits(q1, q2, arm):
        return _JOINT_LIMITS, q1, q2, ex, ey
    return 0, q1, q2, ex, ey


@_jit_inline
def tip_valid(x: float, y: float, arm: FloatArray, obstacles: FloatArray) -> bool:
    """Whether tip position (x, y) [cm] is acceptable on the arm's IK branch and free.

    ``classify_points``'s "acceptable", with the checker's margin; the tip of the pose is
    the point itself.
    """
    cls, _, _, ex, ey = _tip_pose(x, y, arm)
    return cls == 0 and _links_free(ex, ey, x, y, arm, obstacles)


@_jit_inline
def _in_workspace(x: float, y: float, arm: FloatArray) -> bool:
    return arm[9] <= x <= arm[10] and arm[11] <= y <= arm[12]


@_jit
def tip_free(x: float, y: float, arm: FloatArray, obstacles: FloatArray) -> bool:
    """Whether tip position (x, y) [cm] is inside the workspace rectangle and valid."""
    return _in_workspace(x, y, arm) and tip_valid(x, y, arm, obstacles)


@_jit_inline
def _valid(mode: int, a: float, b: float, arm: FloatArray, obstacles: FloatArray) -> bool:
    if mode == _JOINT:
        return joint_valid(a, b, arm, obstacles)
    if mode == _TIP_IN_WORKSPACE and not _in_workspace(a, b, arm):
        return False
    return tip_valid(a, b, arm, obstacles)


@_jit
def _valid_each(poses: FloatArray, mode: int, arm: FloatArray, obstacles: FloatArray) -> BoolArray:
    """One test (``_JOINT``, ``_TIP`` or ``_TIP_IN_WORKSPACE``) on each pose, in one thread."""
    out = np.empty(poses.shape[0], dtype=np.bool_)
    for i in range(poses.shape[0]):
        out[i] = _valid(mode, poses[i, 0], poses[i, 1], arm, obstacles)
    return out


@_jit_parallel
def _valid_parallel(
    poses: FloatArray, mode: int, arm: FloatArray, obstacles: FloatArray
) -> BoolArray:
    """:func:`_valid_each` in chunks split over the CPU cores."""
    n = poses.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for k in numba.prange((n + _CHUNK - 1) // _CHUNK):
        lo, hi = k * _CHUNK, min((k + 1) * _CHUNK, n)
        out[lo:hi] = _valid_each(poses[lo:hi], mode, arm, obstacles)
    return out


@_jit
def _segments_free(
    a: FloatArray, b: FloatArray, step: float, arm: FloatArray, obstacles: FloatArray
) -> tuple[BoolArray, int]:
    out = np.zeros(a.shape[0], dtype=np.bool_)
    tested = 0
    for i in range(a.shape[0]):
        dx, dy = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1]
        n = max(math.ceil(math.sqrt(dx * dx + dy * dy) / step), 1)
        ok = True
        for k in range(n + 1):
            f = k / n
            tested += 1
            if not tip_free(a[i, 0] + f * dx, a[i, 1] + f * dy, arm, obstacles):
                ok = False
                break
        out[i] = ok
    return out, tested


@_jit
def _bisect(
    base: FloatArray,
    direction: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    iterations: int,
    arm: FloatArray,
    obstacles: FloatArray,
) -> FloatArray:
    out = hi.copy()
    for i in range(base.shape[0]):
        a, b = lo[i], hi[i]
        for _ in range(iterations):
            mid = 0.5 * (a + b)
            x = base[i, 0] + mid * direction[i, 0]
            y = base[i, 1] + mid * direction[i, 1]
            if tip_free(x, y, arm, obstacles):
                b = mid
            else:
                a = mid
        out[i] = b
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
            link1[i, j] = _segment_clearance(obstacles, j, 0.0, 0.0, ex, ey) - arm[2]
            link2[i, j] = _segment_clearance(obstacles, j, ex, ey, tx, ty) - arm[2]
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
        x, y = xy[i, 0], xy[i, 1]
        cls, q1, q2, ex, ey = _tip_pose(x, y, arm)
        q[i, 0], q[i, 1] = q1, q2
        if cls == 0:
            c = _links_clearance(ex, ey, x, y, arm, obstacles)
            clear[i] = c
            if not _keeps_margin(c, arm[8]):
                cls = _COLLISION
        classes[i] = cls
    return classes, q, clear


def _obstacle_rows(obstacles: Sequence[Obstacle]) -> FloatArray:
    # Every shape packs as the disc or convex polygon it is exactly (Obstacle.primitive).
    primitives: list[Circle | ConvexPolygon] = []
    for ob in obstacles:
        primitive = getattr(ob, "primitive", None)
        if not isinstance(primitive, Circle | ConvexPolygon):
            raise TypeError(
                f"obstacle shape {getattr(ob, 'shape', type(ob).__name__)!r} gives no disc or "
                f"convex polygon as its primitive (got {primitive!r})"
            )
        primitives.append(primitive)
    v_max = max((len(p.vertices) for p in primitives if isinstance(p, ConvexPolygon)), default=0)
    table = np.zeros((len(obstacles), _HEADER + _PER_VERTEX * v_max))
    for m, poly in enumerate(primitives):
        if isinstance(poly, Circle):
            table[m, :5] = (_KIND_DISC, 0.0, poly.center[0], poly.center[1], poly.radius)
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
    """One scenario's arm, workspace, margin and obstacles, packed for the compiled kernels.

    Attributes:
        arm_row: the arm, the margin and the workspace, shape (13,) (layout in the module doc).
        obstacle_table: the obstacles, shape (M, 5 + 6 V) (layout in the module doc).
    """

    arm_row: FloatArray
    obstacle_table: FloatArray

    @classmethod
    def build(
        cls,
        arm: Arm,
        obstacles: Sequence[Obstacle],
        *,
        min_clearance_cm: float = 0.0,
        workspace: WorkspaceBounds | None = None,
    ) -> FastChecker:
        """Pack an arm and its obstacles; a pose is free when it keeps ``min_clearance_cm``.

        Args:
            arm: the arm (its IK branch decides tip-space poses).
            obstacles: any shapes; each packs as its primitive, a disc or a convex polygon.
            min_clearance_cm: the margin of the margin rule [cm] (module doc): free means a
                clearance > 0 and >= this; 0 is the workspace analysis's rule.
            workspace: the rectangle :meth:`tip_free` keeps the tip in; None for no bound.

        Raises:
            ValueError: a negative or non-finite margin.
        """
        if not (math.isfinite(min_clearance_cm) and min_clearance_cm >= 0.0):
            raise ValueError(f"min_clearance_cm must be finite and >= 0 (got {min_clearance_cm!r})")
        sign = 1.0 if arm.elbow is Elbow.UP else -1.0
        box = (-np.inf, np.inf, -np.inf, np.inf)
        if workspace is not None:
            box = (*workspace.x_range, *workspace.y_range)
        row = np.array(
            [
                *arm.link_lengths,
                arm.link_radius,
                *arm.shoulder_limits,
                *arm.elbow_limits,
                sign,
                min_clearance_cm,
                *box,
            ],
            dtype=np.float64,
        )
        return cls(row, _obstacle_rows(obstacles))

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, min_clearance_cm: float = 0.0) -> FastChecker:
        """Pack a scenario's arm, workspace and obstacles (see :meth:`build`)."""
        return cls.build(
            scenario.arm,
            scenario.obstacles,
            min_clearance_cm=min_clearance_cm,
            workspace=scenario.workspace,
        )

    @property
    def margin_cm(self) -> float:
        """The margin a free pose keeps [cm]."""
        return float(self.arm_row[8])

    def joint_valid(self, q: FloatArray) -> BoolArray:
        """Whether each joint pose, shape (N, 2) [rad], is in the limits and free; shape (N,).

        Splits the poses over the CPU cores (numba's thread pool: not before a fork).
        """
        return _valid_parallel(_poses(q), _JOINT, self.arm_row, self.obstacle_table)

    def tip_valid(self, xy: FloatArray) -> BoolArray:
        """Whether each tip position, shape (N, 2) [cm], is acceptable and free; shape (N,).

        Splits the points over the CPU cores (numba's thread pool: not before a fork).
        """
        return _valid_parallel(_poses(xy), _TIP, self.arm_row, self.obstacle_table)

    def tip_free(self, xy: FloatArray) -> BoolArray:
        """Whether each tip position, shape (N, 2) [cm], is in the workspace and free; (N,).

        One thread (safe before a fork, and quick on the small batches of the grid planners).
        """
        return _valid_each(_poses(xy), _TIP_IN_WORKSPACE, self.arm_row, self.obstacle_table)

    def segments_free(self, a: FloatArray, b: FloatArray, step_cm: float) -> tuple[BoolArray, int]:
        """Whether each tip segment a[i]-b[i] is free at samples at most ``step_cm`` apart.

        A segment of length L is tested at ceil(L / step_cm) + 1 evenly spaced points, its
        ends included, with :func:`tip_free`, stopping at its first blocked one.

        Args:
            a: segment starts, shape (K, 2) [cm].
            b: segment ends, shape (K, 2) [cm].
            step_cm: largest spacing of the samples [cm], > 0.

        Returns:
            (one flag per segment, shape (K,); the number of points tested).
        """
        ok, tested = _segments_free(
            _poses(a), _poses(b), float(step_cm), self.arm_row, self.obstacle_table
        )
        return ok, int(tested)

    def bisect(
        self, base: FloatArray, direction: FloatArray, lo: FloatArray, hi: FloatArray, halvings: int
    ) -> FloatArray:
        """Along rays base[i] + d direction[i], halve each bracket [lo[i], hi[i]] (lo blocked,
        hi free by :func:`tip_free`) ``halvings`` times.

        Args:
            base: ray origins, shape (K, 2) [cm].
            direction: ray directions, shape (K, 2) [cm per unit of d].
            lo: blocked ends of the brackets, shape (K,).
            hi: free ends of the brackets, shape (K,).
            halvings: how many times each bracket is halved, >= 0.

        Returns:
            The free end of each final bracket, shape (K,).
        """
        return _bisect(
            _poses(base),
            _poses(direction),
            np.ascontiguousarray(lo, dtype=np.float64),
            np.ascontiguousarray(hi, dtype=np.float64),
            int(halvings),
            self.arm_row,
            self.obstacle_table,
        )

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

        A pose that breaks the checker's margin is a collision (with margin 0, exactly
        ``classify_points``'s classes).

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

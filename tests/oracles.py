"""Independent oracles for the tests: plain loops, geomdl and scipy, none of the harness's maths.

Each one recomputes a quantity the harness computes, by another route, so that a test
compares two computations instead of the code with itself.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from geomdl import NURBS
from scipy.integrate import quad

from harness.core.scenario import Scenario
from harness.core.workspace import PointClass


def geomdl_curve(
    points: Sequence[Sequence[float]],
    weights: Sequence[float],
    degree: int,
    knots: Sequence[float],
) -> tuple[NURBS.Curve, float, float]:
    """geomdl's NURBS curve of the inputs, its knot vector normalised to [0, 1].

    Returns:
        (curve, lo, hi): the curve and the first and last knot of ``knots``, so that a
        parameter u of ours is (u - lo) / (hi - lo) of geomdl's.
    """
    lo, hi = float(knots[0]), float(knots[-1])
    curve = NURBS.Curve()
    curve.degree = degree
    curve.ctrlpts = [[float(c) for c in p] for p in points]
    curve.weights = [float(w) for w in weights]
    curve.knotvector = [(float(k) - lo) / (hi - lo) for k in knots]
    return curve, lo, hi


def geomdl_arc_length(curve: NURBS.Curve, start: float = 0.0, stop: float = 1.0) -> float:
    """Arc length of a geomdl curve between two of its parameters [its units].

    scipy's adaptive quadrature of |C'(u)| from geomdl's derivatives, one knot span at a time
    because the speed has kinks at the knots.
    """
    knots = sorted({start, stop, *(k for k in curve.knotvector if start < k < stop)})

    def speed(u: float) -> float:
        d = curve.derivatives(u, 1)[1]
        return math.hypot(d[0], d[1])

    total = 0.0
    for a, b in itertools.pairwise(knots):
        value, _ = quad(speed, a, b, epsabs=1e-12, epsrel=1e-12, limit=200)
        total += value
    return total


def scenario_arc_length(scenario_file: Path, planner: str) -> float:
    """Arc length [cm] of a ``[planners.NAME]`` curve, read with tomllib, by geomdl and scipy.

    Knows the ``bezier`` kind (degree = points - 1) and the ``nurbs`` kind with an explicit
    ``knot_vector``; the harness's loader and curve code are not used.
    """
    with scenario_file.open("rb") as fh:
        table = tomllib.load(fh)["planners"][planner]
    points = table["control_points"]
    if table["kind"] == "bezier":
        degree = len(points) - 1
        knots = [0.0] * (degree + 1) + [1.0] * (degree + 1)
    else:
        assert table["kind"] == "nurbs", table["kind"]
        degree = int(table["order"]) - 1
        knots = table["knot_vector"]
    curve, _, _ = geomdl_curve(points, table["weights"], degree, knots)
    return geomdl_arc_length(curve)


def fk_loop(link_lengths: Sequence[float], q: np.ndarray) -> np.ndarray:
    """Tip positions of joint angles, shape (N, 2) [rad] to (N, 2) [cm], one pose at a time.

    The paper's Eq. (1)-(2), written out with ``math`` per sample.
    """
    l1, l2 = link_lengths
    out = []
    for t1, t2 in np.asarray(q, dtype=float):
        out.append(
            (l1 * math.cos(t1) + l2 * math.cos(t1 + t2), l1 * math.sin(t1) + l2 * math.sin(t1 + t2))
        )
    return np.array(out)


def classify_loop(scenario: Scenario, x: float, y: float) -> tuple[int, int]:
    """Class and nearest obstacle of one point, elbow-up, circles only, by plain loops.

    Returns:
        (class, obstacle): a :class:`PointClass` value, and the 0-based index of the obstacle
        nearest to the arm where collision was checked (else -1).
    """
    arm = scenario.arm
    l1, l2 = arm.link_lengths
    r = math.hypot(x, y)
    if r > l1 + l2 + 1e-9:
        return PointClass.OUT_OF_REACH, -1
    if r < abs(l1 - l2) - 1e-9:
        return PointClass.INNER_ZONE, -1
    cos_a = min(max((l1 * l1 + l2 * l2 - r * r) / (2 * l1 * l2), -1.0), 1.0)
    t2 = math.acos(cos_a) - math.pi
    t1 = math.atan2(y, x) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    lo1, hi1 = arm.shoulder_limits
    lo2, hi2 = arm.elbow_limits
    if not (lo1 <= t1 <= hi1 and lo2 <= t2 <= hi2):
        return PointClass.JOINT_LIMITS, -1
    elbow = (l1 * math.cos(t1), l1 * math.sin(t1))
    best, best_j = math.inf, -1
    for j, ob in enumerate(scenario.obstacles):
        assert ob.shape == "circle", "this oracle knows circles only"
        for a, b in (((0.0, 0.0), elbow), (elbow, (x, y))):
            dx, dy = b[0] - a[0], b[1] - a[1]
            px, py = ob.center
            t = ((px - a[0]) * dx + (py - a[1]) * dy) / (dx * dx + dy * dy)
            t = min(max(t, 0.0), 1.0)
            d = math.hypot(px - a[0] - t * dx, py - a[1] - t * dy) - ob.radius - arm.link_radius
            if d < best:
                best, best_j = d, j
    if best <= 0.0:
        return PointClass.COLLISION, best_j
    return PointClass.ACCEPTABLE, best_j


#: Worst ratio of a 16-connected grid path to the straight segment it follows: the widest
#: gap between the stencil's directions is atan(1/2) (26.6 degrees), half of it the detour.
DETOUR_16 = 1.0 / math.cos(0.5 * math.atan(0.5))


#: Points the numpy classifier takes at once in :func:`_free_points`: its arrays (several per
#: obstacle edge) then stay in the CPU's cache, which makes a large batch about a third
#: faster than one call on all of it. Each point's answer is the same either way.
CLASSIFY_CHUNK = 32_768


def _free_points(scenario: Scenario, xy: np.ndarray, margin_cm: float) -> np.ndarray:
    """The numpy classifier's free test: acceptable, in the rectangle, clearance >= margin."""
    from harness.core.workspace import classify_points

    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    ok = np.empty(len(xy), dtype=bool)
    for start in range(0, len(xy), CLASSIFY_CHUNK):
        part = xy[start : start + CLASSIFY_CHUNK]
        c = classify_points(scenario, part)
        inside = (part[:, 0] >= x0) & (part[:, 0] <= x1) & (part[:, 1] >= y0) & (part[:, 1] <= y1)
        free = inside & (c.classes == PointClass.ACCEPTABLE)
        if scenario.obstacles:
            free &= c.min_clearance >= margin_cm
        ok[start : start + len(part)] = free
    return ok


def _segments_free_loop(
    scenario: Scenario,
    a: np.ndarray,
    b: np.ndarray,
    margin_cm: float,
    step_cm: float,
    *,
    ends_free: bool = False,
) -> np.ndarray:
    """Whether each segment a[k]-b[k] is free at samples ``step_cm`` apart (one batch).

    With ``ends_free`` the caller has already found both ends of every segment free, and
    only the samples between them are tested (a segment with none between is free).
    """
    if not len(a):
        return np.zeros(0, dtype=bool)
    n = np.maximum(np.ceil(np.hypot(*(b - a).T) / step_cm).astype(int), 1)
    # Sample k of a segment is at t = k / n, k = 0 .. n, or k = 1 .. n - 1 between the ends.
    skip = 1 if ends_free else 0
    count = n + 1 - 2 * skip
    tested = count > 0
    owner = np.repeat(np.arange(len(a)), count)
    first = np.cumsum(count) - count
    t = (np.arange(owner.size) - first[owner] + skip) / n[owner]
    pts = a[owner] + t[:, None] * (b[owner] - a[owner])
    ok = np.ones(len(a), dtype=bool)
    if owner.size:
        free = _free_points(scenario, pts, margin_cm).astype(np.int8)
        ok[tested] = np.minimum.reduceat(free, first[tested]) == 1
    return ok


def grid_shortest_bounds(
    scenario: Scenario, margin_cm: float, resolution_cm: float = 0.5
) -> tuple[float, float, np.ndarray]:
    """Bounds on the shortest free tip path, from scipy's Dijkstra on a 16-connected grid.

    The grid's nodes are tested with the numpy classifier, each edge at samples 0.6 spacings
    apart;
    start and goal join the free nodes within two spacings that they see. The grid path,
    shortened greedily by segments tested at 0.01 cm, is a free path: its length is an upper
    bound. The grid path's own length over :data:`DETOUR_16`, less one spacing at each end,
    is a lower bound (a grid that resolves every passage follows any path within that
    factor).

    Returns:
        (lower [cm], upper [cm], the shortened path, shape (K, 2) [cm]).

    Raises:
        ValueError: the grid joins no route from start to goal.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    xs = np.arange(x0, x1 + 1e-9, resolution_cm)
    ys = np.arange(y0, y1 + 1e-9, resolution_cm)
    gx, gy = np.meshgrid(xs, ys)
    nodes = np.stack([gx.ravel(), gy.ravel()], axis=1)
    free = _free_points(scenario, nodes, margin_cm).reshape(gx.shape)
    ny, nx = gx.shape
    rows, cols, weights = [], [], []
    for dx, dy in [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]:
        for iy in range(ny):
            jy = iy + dy
            if not 0 <= jy < ny:
                continue
            ix = np.arange(max(0, -dx), min(nx, nx - dx))
            ok = free[iy, ix] & free[jy, ix + dx]
            rows.append(iy * nx + ix[ok])
            cols.append(jy * nx + ix[ok] + dx)
    a, b = np.concatenate(rows), np.concatenate(cols)
    # Both ends of every edge are free nodes: only the samples between them are tested.
    ok = _segments_free_loop(
        scenario, nodes[a], nodes[b], margin_cm, 0.6 * resolution_cm, ends_free=True
    )
    a, b = a[ok], b[ok]
    weights = np.hypot(*(nodes[a] - nodes[b]).T)
    n = len(nodes)
    ends = np.asarray([scenario.start, scenario.goal], dtype=float)
    extra_a, extra_b, extra_w = [], [], []
    for k, p in enumerate(ends):
        d = np.hypot(*(nodes - p).T)
        near = np.flatnonzero((d <= 2.0 * resolution_cm) & free.ravel())
        seen = _segments_free_loop(
            scenario, np.repeat(p[None], near.size, 0), nodes[near], margin_cm, 0.01
        )
        extra_a.append(np.full(int(seen.sum()), n + k))
        extra_b.append(near[seen])
        extra_w.append(d[near[seen]])
    i = np.concatenate([a, *extra_a])
    j = np.concatenate([b, *extra_b])
    w = np.concatenate([weights, *extra_w])
    all_points = np.concatenate([nodes, ends])
    # Edges tested coarsely can cross a thin forbidden sliver: test the route's edges at
    # 0.01 cm, drop those that fail and search again, until the route is free.
    for _ in range(200):
        graph = coo_matrix((w, (i, j)), shape=(n + 2, n + 2)).tocsr()
        dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
        if not math.isfinite(dist[n + 1]):
            raise ValueError("the oracle's grid joins no route from start to goal")
        chain = [n + 1]
        while chain[-1] != n:
            chain.append(int(pred[chain[-1]]))
        chain = chain[::-1]
        points = all_points[chain]
        fine = _segments_free_loop(scenario, points[:-1], points[1:], margin_cm, 0.01)
        if fine.all():
            break
        c = np.asarray(chain)
        u, v = c[:-1][~fine], c[1:][~fine]
        size = n + 2
        cut = np.concatenate([u * size + v, v * size + u])
        keep = ~np.isin(i * size + j, cut)
        i, j, w = i[keep], j[keep], w[keep]
    else:
        raise ValueError("the oracle's route kept crossing slivers")
    # Greedy shortcuts: from each kept vertex, the farthest later vertex it sees (screened
    # at 0.05 cm, the one kept tested at 0.01 cm: every kept segment is tested finely).
    kept, anchor = [points[0]], 0
    while anchor < len(points) - 1:
        later = np.arange(anchor + 1, len(points))
        here = np.repeat(points[anchor][None], later.size, 0)
        seen = np.flatnonzero(_segments_free_loop(scenario, here, points[later], margin_cm, 0.05))
        for k in seen[::-1]:
            fine = _segments_free_loop(
                scenario, points[anchor][None], points[later[k]][None], margin_cm, 0.01
            )
            if fine[0]:
                anchor = int(later[k])
                break
        else:
            raise ValueError(f"the grid path's edge from vertex {anchor} is not free at 0.01 cm")
        kept.append(points[anchor])
    short = np.asarray(kept)
    upper = float(np.hypot(*np.diff(short, axis=0).T).sum())
    lower = float(dist[n + 1]) / DETOUR_16 - 2.0 * resolution_cm
    return lower, upper, short

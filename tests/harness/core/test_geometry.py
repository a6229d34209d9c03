"""Obstacle shapes: signed clearance of segments against independent oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from harness.core.geometry import (
    Circle,
    ConvexPolygon,
    FieldError,
    Rectangle,
    point_segment_distance,
    segment_segment_distance,
)


def _point_segment_loop(p, a, b) -> float:
    ax, ay = a
    bx, by = b
    px, py = p
    dx, dy = bx - ax, by - ay
    t = ((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy)
    t = min(max(t, 0.0), 1.0)
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def _hull_signed_distance(a, b, vertices) -> float:
    """Signed distance of segment ab to a convex polygon via their Minkowski difference.

    The segment overlaps the polygon iff the origin lies in M = polygon - segment; the
    distance is then minus the origin's distance to M's boundary, otherwise its distance to M.
    """
    v = np.asarray(vertices)
    pts = np.vstack([v - np.asarray(a), v - np.asarray(b)])
    hull = ConvexHull(pts)
    offsets = hull.equations[:, 2]  # normal . x + offset <= 0 inside; normals are unit length
    if np.all(offsets < 0.0):
        return float(offsets.max())
    verts = pts[hull.vertices]
    return min(
        _point_segment_loop((0.0, 0.0), verts[i], verts[(i + 1) % len(verts)])
        for i in range(len(verts))
    )


def test_point_segment_distance_equals_a_plain_loop() -> None:
    rng = np.random.default_rng(0)
    p, a, b = (rng.uniform(-10, 10, (200, 2)) for _ in range(3))
    got = point_segment_distance(p, a, b)
    want = [_point_segment_loop(p[i], a[i], b[i]) for i in range(200)]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_crossing_segments_are_at_distance_zero() -> None:
    d = segment_segment_distance(
        np.array([0.0, 0.0]), np.array([2.0, 2.0]), np.array([0.0, 2.0]), np.array([2.0, 0.0])
    )
    assert d == 0.0


def test_circle_clearance_is_distance_to_centre_minus_radius() -> None:
    c = Circle((3.0, 4.0), 1.5)
    got = c.segment_clearance(np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]]))
    assert got[0] == pytest.approx(4.0 - 1.5)
    inside = c.segment_clearance(np.array([[3.0, 4.0]]), np.array([[3.0, 4.5]]))
    assert inside[0] == pytest.approx(-1.5)


@pytest.mark.parametrize("seed", range(4))
def test_polygon_clearance_matches_minkowski_hull_oracle(seed: int) -> None:
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, 7))
    radii = rng.uniform(2.0, 4.0)
    centre = np.array([1.0, -0.5])
    verts = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)]) + centre
    hull = ConvexHull(verts)
    poly = ConvexPolygon(tuple(map(tuple, verts[hull.vertices])))
    a = rng.uniform(-8, 8, (300, 2))
    b = a + rng.uniform(-6, 6, (300, 2))
    got = poly.segment_clearance(a, b)
    want = np.array([_hull_signed_distance(a[i], b[i], poly.vertices) for i in range(300)])
    assert np.any(want < 0) and np.any(want > 0), "the sample must cover both cases"
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_rectangle_penetration_is_the_shortest_way_out() -> None:
    rect = Rectangle((5.0, 2.0), (10.0, 4.0))  # x in [0, 10], y in [0, 4]
    got = rect.segment_clearance(np.array([2.0, 1.0]), np.array([8.0, 1.0]))
    assert float(got) == pytest.approx(-1.0)


def test_rotated_rectangle_is_the_rotated_polygon() -> None:
    rect = Rectangle((1.0, 2.0), (4.0, 2.0), angle=math.pi / 6)
    corners = np.asarray(rect.polygon.vertices)
    centre = corners.mean(axis=0)
    np.testing.assert_allclose(centre, [1.0, 2.0])
    edge = corners[1] - corners[0]
    assert math.atan2(edge[1], edge[0]) == pytest.approx(math.pi / 6)
    assert np.linalg.norm(edge) == pytest.approx(4.0)


def test_polygon_winding_is_normalised_and_contains_works() -> None:
    cw = ConvexPolygon(((0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)))
    ccw = ConvexPolygon(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    pts = np.array([[0.5, 0.5], [1.5, 0.5]])
    assert cw.contains(pts).tolist() == [True, False]
    np.testing.assert_allclose(
        cw.segment_clearance(pts[:1], pts[1:]), ccw.segment_clearance(pts[:1], pts[1:])
    )


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Circle((0.0, 0.0), 0.0), "radius"),
        (lambda: Circle((0.0, 0.0), -1.0), "radius"),
        (lambda: Circle((math.nan, 0.0), 1.0), "center"),
        (lambda: Rectangle((0.0, 0.0), (1.0, 0.0)), "size"),
        (lambda: ConvexPolygon(((0.0, 0.0), (1.0, 0.0))), "vertices"),
        (lambda: ConvexPolygon(((0, 0), (2, 0), (1, 0.2), (2, 2), (0, 2))), "vertices"),
    ],
)
def test_invalid_shapes_name_their_field(make, field: str) -> None:
    with pytest.raises(FieldError) as err:
        make()
    assert err.value.field == field

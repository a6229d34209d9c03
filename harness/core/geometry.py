"""Obstacle shapes in the plane [cm] and the signed clearance of line segments to them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from harness.core.errors import FieldError

if TYPE_CHECKING:
    from typing import Self

    from harness.core.fields import Fields

__all__ = [
    "Circle",
    "ConvexPolygon",
    "Obstacle",
    "Rectangle",
    "point_segment_distance",
    "segment_segment_distance",
]

FloatArray = NDArray[np.float64]

#: Most vertices of one polygon obstacle.
MAX_POLYGON_VERTICES = 256


def _finite_pair(field: str, value: Sequence[float]) -> tuple[float, float]:
    if len(value) != 2:
        raise FieldError(field, "must be a pair [x, y]", list(value))
    x, y = float(value[0]), float(value[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        raise FieldError(field, "must be finite", [x, y])
    return (x, y)


def point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Euclidean distance from points to segments, broadcast over leading axes.

    Args:
        p: points, shape (..., 2) [cm].
        a: segment starts, shape (..., 2) [cm].
        b: segment ends, shape (..., 2) [cm].

    Returns:
        Distances, the broadcast shape of the leading axes [cm].
    """
    ab = b - a
    ap = p - a
    denom = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", ap, ab) / np.where(denom > 0.0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    d = ap - t[..., None] * ab
    return np.sqrt(np.einsum("...i,...i->...", d, d))


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def segment_segment_distance(
    a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray
) -> FloatArray:
    """Distance between segments ab and cd, broadcast over leading axes; 0 where they cross.

    Args:
        a, b: first segments' end points, shape (..., 2) [cm].
        c, d: second segments' end points, shape (..., 2) [cm].

    Returns:
        Distances, the broadcast shape of the leading axes [cm].
    """
    ends = np.minimum(
        np.minimum(point_segment_distance(a, c, d), point_segment_distance(b, c, d)),
        np.minimum(point_segment_distance(c, a, b), point_segment_distance(d, a, b)),
    )
    d1 = _cross(b - a, c - a)
    d2 = _cross(b - a, d - a)
    d3 = _cross(d - c, a - c)
    d4 = _cross(d - c, b - c)
    crossing = (d1 * d2 < 0.0) & (d3 * d4 < 0.0)
    return np.where(crossing, 0.0, ends)


@runtime_checkable
class Obstacle(Protocol):
    """A static obstacle: anything that gives the signed clearance of segments to itself."""

    shape: ClassVar[str]

    @classmethod
    def from_fields(cls, f: Fields) -> Self:
        """Read the obstacle from its ``[[obstacles]]`` table (``shape`` already read)."""
        ...

    @property
    def primitive(self) -> Circle | ConvexPolygon:
        """The disc or convex polygon that is exactly this obstacle.

        The compiled checker, the joint-space proof, MuJoCo's model and the drawing work on
        these two primitives only, so a new shape that is one of them needs no change there.
        """
        ...

    def segment_clearance(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Signed distance [cm] from segments ab (shape (..., 2)) to the obstacle; < 0 inside."""
        ...

    def contains(self, points: FloatArray) -> NDArray[np.bool_]:
        """Whether points of shape (..., 2) [cm] lie inside the obstacle."""
        ...


@dataclass(frozen=True)
class Circle:
    """A disc: the paper's obstacle (Table 1 gives centres and a 10 cm diameter).

    Attributes:
        center: centre (x, y) [cm].
        radius: radius [cm], > 0.
    """

    center: tuple[float, float]
    radius: float
    shape: ClassVar[str] = "circle"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _finite_pair("center", self.center))
        r = float(self.radius)
        if not math.isfinite(r) or r <= 0.0:
            raise FieldError("radius", "must be a positive finite length [cm]", self.radius)
        object.__setattr__(self, "radius", r)

    @classmethod
    def from_fields(cls, f: Fields) -> Circle:
        """``center = [x, y]`` and ``radius`` [cm]."""
        return cls(f.pair("center"), f.number("radius"))

    @property
    def primitive(self) -> Circle:
        """The disc itself."""
        return self

    def segment_clearance(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Signed distance [cm] from segments ab to the disc's boundary; < 0 when they enter it."""
        return point_segment_distance(np.asarray(self.center), a, b) - self.radius

    def contains(self, points: FloatArray) -> NDArray[np.bool_]:
        """Whether points of shape (..., 2) [cm] lie strictly inside the disc."""
        d = np.asarray(points, dtype=float) - np.asarray(self.center)
        return np.einsum("...i,...i->...", d, d) < self.radius**2


@dataclass(frozen=True)
class ConvexPolygon:
    """A convex polygon given by its vertices [cm]; stored counter-clockwise.

    Attributes:
        vertices: at least three (x, y) vertices [cm], in either winding, strictly convex.
    """

    vertices: tuple[tuple[float, float], ...]
    shape: ClassVar[str] = "polygon"

    def __post_init__(self) -> None:
        if len(self.vertices) < 3:
            raise FieldError("vertices", "a polygon needs at least 3 vertices", len(self.vertices))
        verts = [_finite_pair(f"vertices[{i}]", v) for i, v in enumerate(self.vertices)]
        v = np.asarray(verts)
        edges = np.roll(v, -1, axis=0) - v
        following = np.roll(edges, -1, axis=0)
        turns = _cross(edges, following)
        if np.all(turns < 0.0):
            verts = verts[::-1]
        elif not np.all(turns > 0.0):
            raise FieldError(
                "vertices", "must be a strictly convex polygon (no reflex or collinear vertex)"
            )
        # Turns of one sign are not enough: a star turns the same way at every vertex but
        # winds twice. A simple convex polygon turns through exactly one full circle.
        turning = float(np.arctan2(turns, np.einsum("ij,ij->i", edges, following)).sum())
        winds = abs(turning) / (2.0 * math.pi)
        if abs(winds - 1.0) > 1e-6:
            raise FieldError(
                "vertices",
                f"must be a simple convex polygon; these vertices wind {winds:.3g} times "
                "around (the edges cross)",
            )
        object.__setattr__(self, "vertices", tuple(verts))

    @classmethod
    def from_fields(cls, f: Fields) -> ConvexPolygon:
        """``vertices = [[x, y], ...]`` [cm], 3 to :data:`MAX_POLYGON_VERTICES` of them."""
        vertices = f.points("vertices", min_count=3)
        if len(vertices) > MAX_POLYGON_VERTICES:
            f.fail(
                "vertices",
                f"holds {len(vertices)} vertices; at most {MAX_POLYGON_VERTICES} are accepted",
            )
        return cls(vertices)

    @property
    def primitive(self) -> ConvexPolygon:
        """The polygon itself."""
        return self

    @cached_property
    def _v(self) -> FloatArray:
        return np.asarray(self.vertices, dtype=float)

    @cached_property
    def _normals(self) -> FloatArray:
        e = np.roll(self._v, -1, axis=0) - self._v
        n = np.stack([e[:, 1], -e[:, 0]], axis=1)  # outward for counter-clockwise vertices
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def segment_clearance(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Signed distance [cm] from segments ab to the polygon.

        Outside: the Euclidean distance between segment and polygon. Overlapping: minus the
        penetration depth, the shortest translation that separates them, found by the
        separating-axis test over the polygon's edge normals and the segment's normal.
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        v = self._v
        lead = np.broadcast_shapes(a.shape, b.shape)[:-1]
        # Distance to the boundary: each segment against each polygon edge, shape (..., E).
        edge_dist = segment_segment_distance(
            a[..., None, :], b[..., None, :], v, np.roll(v, -1, axis=0)
        ).min(axis=-1)
        # Separating axes: E polygon normals (shared) and one segment normal per segment.
        poly_proj = v @ self._normals.T  # (V, E)
        pmin, pmax = poly_proj.min(axis=0), poly_proj.max(axis=0)
        sa, sb = a @ self._normals.T, b @ self._normals.T  # (..., E)
        over_poly = np.minimum(np.maximum(sa, sb) - pmin, pmax - np.minimum(sa, sb)).min(axis=-1)
        ab = b - a
        seg_n = np.stack([-ab[..., 1], ab[..., 0]], axis=-1)
        seg_n = seg_n / np.linalg.norm(seg_n, axis=-1, keepdims=True)
        s0 = np.einsum("...i,...i->...", a, seg_n)
        vp = np.einsum("...i,vi->...v", seg_n, v)
        over_seg = np.minimum(s0 - vp.min(axis=-1), vp.max(axis=-1) - s0)
        depth = np.minimum(over_poly, over_seg)
        out = np.where(depth > 0.0, -depth, edge_dist)
        return np.broadcast_to(out, lead)

    def contains(self, points: FloatArray) -> NDArray[np.bool_]:
        """Whether points of shape (..., 2) [cm] lie strictly inside the polygon."""
        p = np.asarray(points, dtype=float)
        offsets = (p @ self._normals.T) - np.einsum("ei,ei->e", self._v, self._normals)
        return np.all(offsets < 0.0, axis=-1)


@dataclass(frozen=True)
class Rectangle:
    """A rectangle of any rotation.

    Attributes:
        center: centre (x, y) [cm].
        size: full width and height (along its own axes) [cm], both > 0.
        angle: rotation about the centre, counter-clockwise [rad].
    """

    center: tuple[float, float]
    size: tuple[float, float]
    angle: float = 0.0
    shape: ClassVar[str] = "rectangle"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _finite_pair("center", self.center))
        size = _finite_pair("size", self.size)
        if min(size) <= 0.0:
            raise FieldError("size", "width and height must be positive [cm]", list(size))
        object.__setattr__(self, "size", size)
        if not math.isfinite(float(self.angle)):
            raise FieldError("angle", "must be finite [rad]", self.angle)
        object.__setattr__(self, "angle", float(self.angle))

    @classmethod
    def from_fields(cls, f: Fields) -> Rectangle:
        """``center = [x, y]``, ``size = [width, height]`` [cm] and ``angle`` [rad] (0)."""
        return cls(f.pair("center"), f.pair("size"), f.number("angle", 0.0))

    @property
    def primitive(self) -> ConvexPolygon:
        """Its four corners as a convex polygon."""
        return self.polygon

    @cached_property
    def polygon(self) -> ConvexPolygon:
        """The same rectangle as a counter-clockwise convex polygon."""
        hw, hh = self.size[0] / 2.0, self.size[1] / 2.0
        c, s = math.cos(self.angle), math.sin(self.angle)
        corners = [(-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh)]
        return ConvexPolygon(
            tuple(
                (self.center[0] + c * x - s * y, self.center[1] + s * x + c * y) for x, y in corners
            )
        )

    def segment_clearance(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Signed distance [cm] from segments ab to the rectangle; < 0 when they overlap it."""
        return self.polygon.segment_clearance(a, b)

    def contains(self, points: FloatArray) -> NDArray[np.bool_]:
        """Whether points of shape (..., 2) [cm] lie strictly inside the rectangle."""
        return self.polygon.contains(points)

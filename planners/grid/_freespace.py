"""The tip-space free region the grid planners search: acceptable poses with a clearance margin.

With the scenario's IK branch fixed, every tip point has one pose, so the free space is the
acceptable region of the workspace map (inside the workspace rectangle), shrunk by the
clearance margin under the margin rule of :mod:`harness.core.collision` (free: a clearance
> 0 and >= the margin). Every test is exact geometry and is counted: the compiled checker
(:class:`harness.core.checker.FastChecker`) answers, or, for an obstacle shape it has no
kernel for, :func:`harness.core.workspace.classify_points`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from harness.core.checker import FastChecker
from harness.core.collision import keeps_margin
from harness.core.scenario import Scenario
from harness.core.workspace import PointClass, classify_points

__all__ = ["FreeSpace", "Grid"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass
class FreeSpace:
    """Membership of tip points in the free region, counting every point tested.

    Attributes:
        scenario: the problem.
        margin_cm: clearance every free point keeps from every obstacle [cm], >= 0; a point
            with clearance exactly ``margin_cm`` is free when the margin is positive, and
            never when it is 0 (a touching pose is a collision): the margin rule.
        checks: number of tip points classified so far.
        compiled: use the compiled checker where it applies (the default).
    """

    scenario: Scenario
    margin_cm: float
    checks: int = field(default=0)
    compiled: bool = True

    def __post_init__(self) -> None:
        self._checker: FastChecker | None = None
        if self.compiled:
            self._checker = FastChecker.from_scenario(
                self.scenario, min_clearance_cm=self.margin_cm
            )

    def free(self, xy: FloatArray) -> BoolArray:
        """Whether each tip point of shape (N, 2) [cm] is free, shape (N,).

        The compiled checker answers when every obstacle is a shape it knows; otherwise (or
        with ``compiled=False``) the numpy classifier does, with the same rules.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        self.checks += len(xy)
        if self._checker is not None:
            return self._checker.tip_free(xy)
        (x0, x1), (y0, y1) = self.scenario.workspace.x_range, self.scenario.workspace.y_range
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        found = classify_points(self.scenario, xy)
        ok = inside & (found.classes == PointClass.ACCEPTABLE)
        return np.asarray(ok & keeps_margin(found.min_clearance, self.margin_cm))

    def bisect(
        self,
        base: FloatArray,
        direction: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        iterations: int,
    ) -> FloatArray:
        """Along rays base[i] + d direction[i] (shape (K, 2) each), halve each bracket
        [lo[i], hi[i]] (lo blocked, hi free) ``iterations`` times.

        Returns:
            The free end of each final bracket, shape (K,).
        """
        if not len(base):
            return np.asarray(hi, dtype=float).copy()
        if self._checker is not None:
            self.checks += len(base) * iterations
            return self._checker.bisect(base, direction, lo, hi, iterations)
        lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            ok = self.free(base + mid[:, None] * direction)
            hi, lo = np.where(ok, mid, hi), np.where(ok, lo, mid)
        return hi

    def segments_free(self, a: FloatArray, b: FloatArray, step_cm: float) -> BoolArray:
        """Whether each segment a[i]-b[i] is free at samples no farther apart than ``step_cm``.

        Args:
            a: segment starts, shape (K, 2) [cm].
            b: segment ends, shape (K, 2) [cm].
            step_cm: largest spacing of the samples along a segment [cm] (ends included).

        Returns:
            One flag per segment, shape (K,).
        """
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        if not len(a):
            return np.zeros(0, dtype=bool)
        if self._checker is not None:
            ok, tested = self._checker.segments_free(a, b, step_cm)
            self.checks += tested
            return ok
        n = np.maximum(np.ceil(np.hypot(*(b - a).T) / step_cm).astype(int), 1)
        owner = np.repeat(np.arange(len(a)), n + 1)
        start = np.concatenate([[0], np.cumsum(n + 1)[:-1]])
        k = np.arange(owner.size) - start[owner]
        t = (k / n[owner])[:, None]
        pts = a[owner] + t * (b[owner] - a[owner])
        ok = self.free(pts)
        return np.logical_and.reduceat(ok, start)


@dataclass(frozen=True)
class Grid:
    """A regular grid over the workspace rectangle with the free flag of each node.

    Attributes:
        x: abscissae, shape (nx,) [cm].
        y: ordinates, shape (ny,) [cm].
        free: whether each node is free, shape (ny, nx).
        resolution_cm: spacing [cm].
    """

    x: FloatArray
    y: FloatArray
    free: BoolArray
    resolution_cm: float

    @staticmethod
    def shape(scenario: Scenario, resolution_cm: float) -> tuple[int, int]:
        """(ny, nx) of a grid of spacing ``resolution_cm`` [cm] over the workspace."""
        (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
        nx = math.floor((x1 - x0) / resolution_cm + 1e-9) + 1
        ny = math.floor((y1 - y0) / resolution_cm + 1e-9) + 1
        return ny, nx

    @classmethod
    def build(cls, space: FreeSpace, resolution_cm: float) -> Grid:
        """Classify every node of a grid of spacing ``resolution_cm`` over the workspace.

        Nodes beyond the arm's reach or inside its inner radius are never classified.
        """
        ws, arm = space.scenario.workspace, space.scenario.arm
        x0, y0 = ws.x_range[0], ws.y_range[0]
        ny, nx = cls.shape(space.scenario, resolution_cm)
        x = np.asarray(x0 + resolution_cm * np.arange(nx), dtype=np.float64)
        y = np.asarray(y0 + resolution_cm * np.arange(ny), dtype=np.float64)
        gx, gy = np.meshgrid(x, y)
        r = np.hypot(gx, gy)
        live = (r <= arm.reach) & (r >= arm.effective_inner_radius - 1e-9)
        free = np.zeros((ny, nx), dtype=bool)
        free[live] = space.free(np.stack([gx[live], gy[live]], axis=1))
        return cls(x, y, free, float(resolution_cm))

    def point(self, flat: NDArray[np.intp]) -> FloatArray:
        """Positions of nodes by flat index (row-major, shape (ny, nx)), shape (K, 2) [cm]."""
        iy, ix = np.divmod(np.asarray(flat), self.x.size)
        return np.stack([self.x[ix], self.y[iy]], axis=-1)

    def nearest_nodes(self, p: tuple[float, float], radius_cm: float) -> NDArray[np.intp]:
        """Flat indices of the free nodes within ``radius_cm`` of ``p``, nearest first."""
        d = np.hypot(*(self.point(np.arange(self.free.size)) - np.asarray(p)).T)
        near = np.flatnonzero((d <= radius_cm) & self.free.ravel())
        return near[np.argsort(d[near], kind="stable")]

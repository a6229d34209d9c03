"""Proof that no free path exists: a flood fill over joint-space cells that are not proven blocked.

With the IK branch fixed, tip paths in the free region and joint paths on that branch are the
same paths, so connectivity can be decided in joint space, where the arm moves boundedly: over
a cell of half-widths (h1, h2) [rad] no point of link 1 moves farther than l1 h1 from where it
is at the cell's centre, and no point of link 2 (the tip included) farther than
l1 h1 + l2 (h1 + h2). The signed clearance of a link to an obstacle (negative when they
overlap) changes by at most the link's displacement, so a cell whose centre pose misses the
margin by more than that bound, on either link or with the tip outside the workspace rectangle
by more than it, holds no free pose at all: it is *blocked*. A second, much tighter test
follows one point of the link, the one nearest to (or deepest in) the obstacle at the cell's
centre: its signed distance to a convex obstacle is a convex function of its position, so
over the cell it is at most its largest value at the cell's four corners plus how far the
point's curved path strays from the corners' bilinear blend (second order in the cell's
size). When that sum, less the link radius, misses the margin, the cell is blocked too.
Both tests err only towards
"not blocked", so when the start's cell and the goal's cell are not joined through
face-adjacent cells that are not blocked, no free path joins the start and the goal. Cells
whose bound straddles the margin are split in four, level after level, only inside the start's
component (a cell outside it can never join it again), until either the goal's cell falls out
of the start's component, which proves disconnection, or the finest level is reached, which
proves nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from harness.core.checker import FastChecker
from harness.core.collision import keeps_margin
from harness.core.geometry import Circle, Obstacle, point_segment_distance
from harness.core.kinematics import Arm, Elbow, forward_kinematics, inverse_kinematics
from harness.core.scenario import Scenario

__all__ = ["Disconnection", "prove_disconnected"]

FloatArray = NDArray[np.float64]

#: Cell states.
BLOCKED, MIXED, FREE = np.int8(0), np.int8(1), np.int8(2)
#: Cells along the shoulder axis at the first level.
BASE_CELLS = 96
#: The finest level's displacement bound [cm]: no proof is tried beyond it.
FINEST_BOUND_CM = 0.01
#: Most cells of one level (a dense array of that many int8 is allocated).
MAX_CELLS = 1 << 23
_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]])


@dataclass(frozen=True)
class Disconnection:
    """A proof that no free path joins the start and the goal.

    Attributes:
        cells: the finest grid's cells along the shoulder and elbow axes.
        step_rad: that grid's cell widths (shoulder, elbow) [rad].
        bound_cm: the most any point of the arm moves within one of its cells [cm]: the
            resolution of the proof (a pose is tested, and a cell declared blocked, only
            where its clearance misses the margin by more than this).
        levels: refinement levels run.
        poses: cell centres whose clearance was computed [count].
    """

    cells: tuple[int, int]
    step_rad: tuple[float, float]
    bound_cm: float
    levels: int
    poses: int

    def describe(self) -> str:
        """One line for a ``NoPath`` message."""
        return (
            f"proved: no joint-space path through cells of {self.step_rad[0]:.2e} x "
            f"{self.step_rad[1]:.2e} rad (the arm moves at most {self.bound_cm:.3g} cm in one)"
        )


def _domain(scenario: Scenario) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """Joint ranges holding every in-limit pose of the arm's IK branch, or None (no proof).

    The IK's shoulder angle is the tip's polar angle minus an offset in [-pi, pi]; with the
    workspace in y >= 0 that angle lies in [0, pi], so [-pi, 2 pi] covers every IK pose and
    the map from tips to poses is continuous. Below y = 0 the polar angle wraps and this
    argument does not hold.
    """
    arm = scenario.arm
    if scenario.workspace.y_range[0] < 0.0:
        return None
    s_lo, s_hi = max(arm.shoulder_limits[0], -math.pi), min(arm.shoulder_limits[1], 2 * math.pi)
    e_lo, e_hi = arm.elbow_limits
    if arm.elbow is Elbow.UP:
        e_lo, e_hi = max(e_lo, -math.pi), min(e_hi, 0.0)
    else:
        e_lo, e_hi = max(e_lo, 0.0), min(e_hi, math.pi)
    if s_hi <= s_lo or e_hi <= e_lo:
        return None
    return (s_lo, s_hi), (e_lo, e_hi)


class _Clearance:
    """Per-link signed clearance of poses, shape (N, 2) [cm], by the compiled checker."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._fast = FastChecker.from_scenario(scenario)

    def __call__(self, q: FloatArray) -> tuple[FloatArray, NDArray[np.intp]]:
        """(per-link smallest clearance, (N, 2) [cm]; the obstacle giving it, (N, 2))."""
        if not self.scenario.obstacles:
            return np.full((len(q), 2), np.inf), np.zeros((len(q), 2), dtype=np.intp)
        c1, c2 = self._fast.link_clearance(q)
        c = np.stack([c1.min(axis=1), c2.min(axis=1)], axis=1)
        return c, np.stack([c1.argmin(axis=1), c2.argmin(axis=1)], axis=1)


#: Samples along a link where the witness point is sought.
_WITNESS_SAMPLES = 17


def _point_signed_distance(obstacle: Obstacle, x: FloatArray) -> FloatArray:
    """Signed distance [cm] of points (N, 2) to a convex obstacle, < 0 inside; convex in x."""
    poly = obstacle.primitive
    if isinstance(poly, Circle):
        return np.hypot(*(x - np.asarray(poly.center)).T) - poly.radius
    v = np.asarray(poly.vertices, dtype=float)
    w = np.roll(v, -1, axis=0)
    e = w - v
    n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.hypot(*e.T)[:, None]  # outward (CCW)
    offset = x @ n.T - np.einsum("ei,ei->e", v, n)  # (N, E)
    out = offset.max(axis=1)
    away = np.flatnonzero(out >= 0.0)
    if away.size:
        out[away] = point_segment_distance(x[away, None, :], v[None], w[None]).min(axis=1)
    return out


def _link_point(arm: Arm, q: FloatArray, link: NDArray[np.intp], rho: FloatArray) -> FloatArray:
    """The point at ``rho`` [cm] from the base (link 0) or the elbow (link 1), shape (N, 2)."""
    l1 = arm.link_lengths[0]
    u1 = np.stack([np.cos(q[:, 0]), np.sin(q[:, 0])], axis=1)
    u2 = np.stack([np.cos(q[:, 0] + q[:, 1]), np.sin(q[:, 0] + q[:, 1])], axis=1)
    on_first = (link == 0)[:, None]
    return np.where(on_first, rho[:, None] * u1, l1 * u1 + rho[:, None] * u2)


def _witness_blocked(
    scenario: Scenario,
    q: FloatArray,
    c: FloatArray,
    nearest: NDArray[np.intp],
    width: FloatArray,
    margin_cm: float,
) -> NDArray[np.bool_]:
    """The tight test: cells (centres ``q``, widths ``width`` [rad]) whose witness point
    misses the margin at all four corners, by more than the curvature term.

    Args:
        c: per-link smallest clearance at the centres, shape (N, 2) [cm].
        nearest: the obstacle nearest to each link at the centres, shape (N, 2).
    """
    arm = scenario.arm
    l1, l2 = arm.link_lengths
    link = np.argmin(c, axis=1)
    ob = nearest[np.arange(len(q)), link]
    length = np.where(link == 0, l1, l2)
    frac = np.linspace(0.0, 1.0, _WITNESS_SAMPLES)
    rho = np.empty(len(q))
    for j in np.unique(ob):
        sel = np.flatnonzero(ob == j)
        r = np.repeat(length[sel], frac.size) * np.tile(frac, sel.size)
        pts = _link_point(
            arm, np.repeat(q[sel], frac.size, axis=0), np.repeat(link[sel], frac.size), r
        )
        sd = _point_signed_distance(scenario.obstacles[j], pts).reshape(sel.size, frac.size)
        rho[sel] = length[sel] * frac[np.argmin(sd, axis=1)]
    worst = np.full(len(q), -np.inf)
    for d1, d2 in ((-0.5, -0.5), (-0.5, 0.5), (0.5, -0.5), (0.5, 0.5)):
        corner = q + np.array([d1, d2]) * width
        pts = _link_point(arm, corner, link, rho)
        at_corner = np.empty(len(q))
        for j in np.unique(ob):
            sel = np.flatnonzero(ob == j)
            at_corner[sel] = _point_signed_distance(scenario.obstacles[j], pts[sel])
        worst = np.maximum(worst, at_corner)
    # Bilinear interpolation error of the point's path: widths squared over 8 times the
    # second derivatives, |d2x/dq1^2| <= l1 + rho (link 2) or rho (link 1), |d2x/dq2^2| <= rho.
    curl = np.where(
        link == 0,
        width[0] ** 2 * rho / 8.0,
        (width[0] ** 2 * (l1 + rho) + width[1] ** 2 * rho) / 8.0,
    )
    return np.asarray(~keeps_margin(worst + curl + 1e-9 - arm.link_radius, margin_cm))


def _classify(
    scenario: Scenario,
    clearance: _Clearance,
    q: FloatArray,
    half: tuple[float, float],
    margin_cm: float,
) -> NDArray[np.int8]:
    """BLOCKED, MIXED or FREE for cells centred at ``q`` (N, 2) [rad], half-widths ``half``."""
    l1, l2 = scenario.arm.link_lengths
    d1 = l1 * half[0]
    d2 = l1 * half[0] + l2 * (half[0] + half[1])
    c, nearest = clearance(q)
    _, tip = forward_kinematics(scenario.arm, q)
    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    x, y = tip[:, 0], tip[:, 1]
    outside = (x < x0 - d2) | (x > x1 + d2) | (y < y0 - d2) | (y > y1 + d2)
    inside = (x >= x0 + d2) & (x <= x1 - d2) & (y >= y0 + d2) & (y <= y1 - d2)
    # The margin rule is monotone in the clearance: a cell is blocked where the largest
    # clearance it can hold breaks it, free where the smallest keeps it.
    blocked = outside | ~keeps_margin(c[:, 0] + d1, margin_cm)
    blocked |= ~keeps_margin(c[:, 1] + d2, margin_cm)
    clear = inside & keeps_margin(c[:, 0] - d1, margin_cm) & keeps_margin(c[:, 1] - d2, margin_cm)
    # The witness can miss the margin at every corner only where the centre pose does.
    tight = ~blocked & ~clear & ~keeps_margin(c.min(axis=1), margin_cm)
    if scenario.obstacles and tight.any():
        k = np.flatnonzero(tight)
        width = np.array([2.0 * half[0], 2.0 * half[1]])
        blocked[k] = _witness_blocked(scenario, q[k], c[k], nearest[k], width, margin_cm)
    return np.where(blocked, BLOCKED, np.where(clear, FREE, MIXED)).astype(np.int8)


def _cell_of(
    q: FloatArray, lo: FloatArray, width: FloatArray, shape: tuple[int, int]
) -> tuple[int, int]:
    i = int(np.clip(math.floor((q[0] - lo[0]) / width[0]), 0, shape[0] - 1))
    j = int(np.clip(math.floor((q[1] - lo[1]) / width[1]), 0, shape[1] - 1))
    return i, j


def prove_disconnected(
    scenario: Scenario, margin_cm: float, *, finest_bound_cm: float = FINEST_BOUND_CM
) -> Disconnection | None:
    """Prove that no path with clearance ``margin_cm`` joins the scenario's start and goal.

    Args:
        scenario: the problem (its IK branch, joint limits, workspace and obstacles).
        margin_cm: the clearance a free pose keeps [cm], by the margin rule of
            :mod:`harness.core.collision` (a clearance > 0 and >= the margin).
        finest_bound_cm: stop refining once a cell's displacement bound is below this [cm].

    Returns:
        The proof, or None when none was found down to the finest level (a path may exist).
    """
    dom = _domain(scenario)
    if dom is None:
        return None
    (s_lo, s_hi), (e_lo, e_hi) = dom
    l1, l2 = scenario.arm.link_lengths
    n1 = BASE_CELLS
    # Widths chosen so that both terms of link 2's bound are about equal.
    h1 = (s_hi - s_lo) / (2 * n1)
    n2 = max(math.ceil((e_hi - e_lo) * l2 / (2 * (l1 + l2) * h1)), 2)
    lo = np.array([s_lo, e_lo])
    q_start = inverse_kinematics(scenario.arm, np.asarray([scenario.start]), check=False)[0]
    q_goal = inverse_kinematics(scenario.arm, np.asarray([scenario.goal]), check=False)[0]
    clearance = _Clearance(scenario)
    state: NDArray[np.int8] | None = None
    poses = 0
    level = 0
    while True:
        shape = (n1 << level, n2 << level)
        width = np.array([(s_hi - s_lo) / shape[0], (e_hi - e_lo) / shape[1]])
        half = (0.5 * width[0], 0.5 * width[1])
        bound = l1 * half[0] + l2 * (half[0] + half[1])
        if state is None:
            todo = np.ones(shape, dtype=bool)
            state = np.full(shape, MIXED, dtype=np.int8)
        else:
            state = np.repeat(np.repeat(state, 2, axis=0), 2, axis=1)
            todo = state == MIXED
        idx = np.nonzero(todo)
        centres = lo + (np.stack(idx, axis=1) + 0.5) * width
        state[idx] = _classify(scenario, clearance, centres, half, margin_cm)
        poses += len(centres)
        labels, _ = ndimage.label(state != BLOCKED, structure=_FOUR)
        a = labels[_cell_of(q_start, lo, width, shape)]
        b = labels[_cell_of(q_goal, lo, width, shape)]
        if a == 0 or a != b:
            return Disconnection(shape, (float(width[0]), float(width[1])), bound, level + 1, poses)
        finer = (shape[0] * 2) * (shape[1] * 2)
        if bound / 2 < finest_bound_cm or finer > MAX_CELLS:
            return None
        # Only the start's component can still join the goal: the rest need no refining.
        state[labels != a] = BLOCKED
        level += 1

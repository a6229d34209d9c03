"""A* on the joint-space grid: the torus of both joint angles, cut by the joint limits.

PythonRobotics' arm example solves this problem but ranks its open list by the heuristic
alone (greedy best-first); this one ranks by cost so far plus heuristic. Nodes are poses on
a regular grid of (theta1, theta2) inside the limits; a node is free when both links clear
every obstacle by the margin and the tip lies in the workspace rectangle. Moves cost their
joint-space length [rad]; the heuristic, the straight joint-space distance to the goal pose,
is admissible. Both branches of the IK are on the grid, so the path may change branch
through the stretched arm. Length is reported in tip space [cm] and joint space [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from harness.core.collision import clearance, keeps_margin
from harness.core.fields import Fields
from harness.core.kinematics import forward_kinematics, inverse_kinematics
from harness.core.scenario import Scenario
from planners import BudgetTracker, Found, NoPath, Planner, PlanningError, SampledPath
from planners.grid._bounds import (
    axis_size,
    read_joint_resolution,
    read_safety,
    read_sample_step_rad,
)
from planners.grid._graph import GridGraph, SearchResult, astar, grid_graph
from planners.grid.shortest import DEFAULT_SAFETY_CM, MAX_LAZY_ROUNDS

__all__ = ["PLANNER", "JointAStarPlanner", "JointSpace"]

FloatArray = NDArray[np.float64]
DEFAULT_RESOLUTION_RAD = 0.02
DEFAULT_SAMPLE_STEP_RAD = 0.005
CHECK_STEP_RAD = 0.002


class JointSpace:
    """Free poses of the arm in joint space, counting every pose tested.

    Attributes:
        scenario: the problem.
        margin_cm: clearance kept from every obstacle [cm] (strict when 0).
        checks: poses tested so far.
    """

    def __init__(self, scenario: Scenario, margin_cm: float) -> None:
        self.scenario = scenario
        self.margin_cm = margin_cm
        self.checks = 0

    def free(self, q: FloatArray) -> NDArray[np.bool_]:
        """Whether each pose of shape (N, 2) [rad] is free, shape (N,)."""
        q = np.asarray(q, dtype=float).reshape(-1, 2)
        self.checks += len(q)
        sc = self.scenario
        _, tip = forward_kinematics(sc.arm, q)
        (x0, x1), (y0, y1) = sc.workspace.x_range, sc.workspace.y_range
        ok = sc.arm.within_limits(q)
        ok &= (tip[:, 0] >= x0) & (tip[:, 0] <= x1) & (tip[:, 1] >= y0) & (tip[:, 1] <= y1)
        if sc.obstacles:
            c = clearance(sc.arm, sc.obstacles, q).min(axis=1)
            ok &= keeps_margin(c, self.margin_cm)
        return np.asarray(ok)

    def segments_free(self, a: FloatArray, b: FloatArray, step_rad: float) -> NDArray[np.bool_]:
        """Whether each joint-linear motion a[i] -> b[i] is free at samples ``step_rad`` apart."""
        n = np.maximum(np.ceil(np.abs(b - a).max(axis=1) / step_rad).astype(int), 1)
        owner = np.repeat(np.arange(len(a)), n + 1)
        first = np.concatenate([[0], np.cumsum(n + 1)[:-1]])
        frac = ((np.arange(owner.size) - first[owner]) / n[owner])[:, None]
        ok = self.free(a[owner] + frac * (b[owner] - a[owner]))
        return np.logical_and.reduceat(ok, first)


@dataclass(frozen=True)
class _JointGrid:
    """The regular grid of poses inside the joint limits.

    Attributes:
        nodes_q: every node's pose, row by row, shape (n, 2) [rad].
        free: which nodes are free, shape (rows, columns).
        step: the grid spacing along each joint [rad].
        wrap: whether each joint's axis wraps round (a range of a full turn or more).
    """

    nodes_q: FloatArray
    free: NDArray[np.bool_]
    step: tuple[float, float]
    wrap: tuple[bool, bool]


def _axis(lo: float, hi: float, step: float) -> tuple[FloatArray, bool]:
    """Grid values over [lo, hi]; a range of a full turn or more wraps round."""
    n = axis_size(lo, hi, step)
    if hi - lo >= 2.0 * math.pi - 1e-12:
        return np.asarray(lo + (2.0 * math.pi / n) * np.arange(n), dtype=np.float64), True
    return np.asarray(lo + step * np.arange(n), dtype=np.float64), False


class JointAStarPlanner(Planner):
    """A* on the joint-angle grid with the joint limits.

    Scenario inputs (``[planners.NAME]`` with ``kind = "astar_joint"``), all optional:
    ``resolution_rad`` (grid spacing, default 0.02), ``safety_cm`` (clearance kept on top of
    ``[task] min_clearance_cm``, default 0.01), ``sample_step_rad`` (output sample spacing
    along each joint, default 0.005); work budgets ``budget_checks`` (poses tested: the
    grid, the end links and the lazy segment tests) and ``budget_iterations`` (nodes
    expanded over the lazy rounds), judged after the grid and after every search round.
    """

    kind = "astar_joint"
    work_units = ("checks", "iterations")
    input_names = ("resolution_rad", "safety_cm", "sample_step_rad")

    def __init__(
        self,
        name: str,
        *,
        resolution_rad: float = DEFAULT_RESOLUTION_RAD,
        safety_cm: float = DEFAULT_SAFETY_CM,
        sample_step_rad: float = DEFAULT_SAMPLE_STEP_RAD,
    ) -> None:
        super().__init__(name)
        self.resolution_rad = resolution_rad
        self.safety_cm = safety_cm
        self.sample_step_rad = sample_step_rad

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> JointAStarPlanner:
        """Read ``resolution_rad``, ``safety_cm`` and ``sample_step_rad`` within the bounds of
        :mod:`planners.grid._bounds` (the joint grid holds at most ``MAX_GRID_POINTS``)."""
        res = read_joint_resolution(fields, "resolution_rad", DEFAULT_RESOLUTION_RAD)
        safety = read_safety(fields, DEFAULT_SAFETY_CM)
        step = read_sample_step_rad(fields, DEFAULT_SAMPLE_STEP_RAD)
        return cls(name, resolution_rad=res, safety_cm=safety, sample_step_rad=step)

    def search(self, scenario: Scenario, tracker: BudgetTracker, *, seed: int) -> Found:
        """Search the joint grid; deterministic, so ``seed`` is unused.

        Raises:
            NoPath: no route on the grid.
        """
        arm = scenario.arm
        space = JointSpace(scenario, scenario.min_clearance_cm + self.safety_cm)
        a1, wrap1 = _axis(*arm.shoulder_limits, self.resolution_rad)
        a2, wrap2 = _axis(*arm.elbow_limits, self.resolution_rad)
        g1, g2 = np.meshgrid(a1, a2)
        nodes_q = np.stack([g1.ravel(), g2.ravel()], axis=1)
        free = space.free(nodes_q).reshape(g1.shape)
        tracker.check(checks=space.checks)
        grid = _JointGrid(
            nodes_q, free, (float(a1[1] - a1[0]), float(a2[1] - a2[0])), (wrap1, wrap2)
        )
        q_ends = inverse_kinematics(arm, np.asarray([scenario.start, scenario.goal]))
        graph = self._with_ends(space, grid, q_ends)
        q, found, expanded, rounds = self._lazy_route(
            space, grid, graph, np.concatenate([nodes_q, q_ends]), tracker
        )
        return Found(
            lambda: self._sampled(scenario, q),
            checks=space.checks,
            iterations=expanded,
            states=int(free.sum()),
            extra={
                # The samples are joint-linear between the vertices: the same length.
                "joint_length_rad": float(np.hypot(*np.diff(q, axis=0).T).sum()),
                "graph_cost_rad": found.cost,
                "search_rounds": float(rounds),
            },
        )

    def _with_ends(self, space: JointSpace, grid: _JointGrid, q_ends: FloatArray) -> GridGraph:
        """The grid graph with the start and goal poses ``q_ends`` (2, 2) [rad] as its last two
        nodes, each joined to the free grid nodes within 2.5 steps that it reaches freely.

        Raises:
            NoPath: ``start_enclosed`` or ``goal_enclosed`` when one reaches no free node.
        """
        graph = grid_graph(grid.free, grid.step, connectivity=8, wrap=grid.wrap)
        n = graph.n_nodes
        extra_i, extra_j, extra_w = [], [], []
        ends = (("start", q_ends[0]), ("goal", q_ends[1]))
        for node, (label, q0) in zip((n, n + 1), ends, strict=True):
            dq = _delta(grid.nodes_q, q0, *grid.wrap)
            near = np.flatnonzero(
                (np.abs(dq) <= 2.5 * np.array(grid.step)).all(axis=1) & grid.free.ravel()
            )
            ok = space.segments_free(
                np.repeat(q0[None], near.size, 0), q0 + dq[near], CHECK_STEP_RAD
            )
            if not ok.any():
                reason = "start_enclosed" if label == "start" else "goal_enclosed"
                raise NoPath(self.name, reason, "no free joint-grid node next to it")
            extra_i.append(np.full(int(ok.sum()), node))
            extra_j.append(near[ok])
            extra_w.append(np.hypot(*dq[near[ok]].T))
        return graph.with_edges(
            np.concatenate(extra_i), np.concatenate(extra_j), np.concatenate(extra_w), 2
        )

    def _lazy_route(
        self,
        space: JointSpace,
        grid: _JointGrid,
        graph: GridGraph,
        points: FloatArray,
        tracker: BudgetTracker,
    ) -> tuple[FloatArray, SearchResult, int, int]:
        """A* from the start node to the goal node (the last two of ``graph``), each route's
        segments then tested finely and the failing edges removed until a route is free.

        Args:
            space: the free poses (its ``checks`` count the tests).
            grid: the joint grid.
            graph: the grid graph with the start and goal nodes.
            points: every node's pose, shape (n + 2, 2) [rad].
            tracker: the run's budget, judged after every search and every segment test.

        Returns:
            (the route's poses, shape (K, 2) [rad], unwrapped; the last search; the nodes
            expanded over the rounds; the rounds).

        Raises:
            NoPath: ``disconnected`` when no route joins them.
            PlanningError: no free route after ``MAX_LAZY_ROUNDS`` rounds.
        """
        n = graph.n_nodes - 2
        goal_q = points[-1]
        p1, p2 = points[:, 0].tolist(), points[:, 1].tolist()
        span = tuple(2.0 * math.pi if w else math.inf for w in grid.wrap)

        def heuristic(k: int) -> float:
            e1, e2 = abs(p1[k] - goal_q[0]), abs(p2[k] - goal_q[1])
            return math.hypot(min(e1, span[0] - e1), min(e2, span[1] - e2))

        expanded = rounds = 0
        while True:
            rounds += 1
            if rounds > MAX_LAZY_ROUNDS:
                raise PlanningError(
                    f"planner {self.name!r}: the joint route kept crossing obstacles"
                )
            found = astar(graph.matrix(), n, n + 1, heuristic)
            expanded += found.expanded
            tracker.check(checks=space.checks, iterations=expanded)
            if not math.isfinite(found.cost):
                raise NoPath(self.name, "disconnected", "no route on the joint grid")
            q = _unwrap(points[found.nodes], *grid.wrap)
            ok = space.segments_free(q[:-1], q[1:], CHECK_STEP_RAD)
            tracker.check(checks=space.checks, iterations=expanded)
            if ok.all():
                return q, found, expanded, rounds
            bad = {(int(found.nodes[k]), int(found.nodes[k + 1])) for k in np.flatnonzero(~ok)}
            bad |= {(b, a) for a, b in bad}
            graph = graph.without_edges(
                np.array([(int(a), int(b)) in bad for a, b in zip(graph.i, graph.j, strict=True)])
            )

    def _sampled(self, scenario: Scenario, q: FloatArray) -> SampledPath:
        """The joint path through the vertices ``q`` (K, 2) [rad], sampled at most
        ``sample_step_rad`` apart per joint, with its tip path; the parameter is the joint-space
        arc length [rad]."""
        q_path = _resample_joint(q, self.sample_step_rad)
        _, tip = forward_kinematics(scenario.arm, q_path)
        tip[0], tip[-1] = scenario.start, scenario.goal
        u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(q_path, axis=0).T))])
        return SampledPath(u, tip, q_path)


def _delta(q: FloatArray, q0: FloatArray, wrap1: bool, wrap2: bool) -> FloatArray:
    """q - q0 per joint, the short way round on a wrapped axis, shape (N, 2) [rad]."""
    d = q - q0
    for j, w in enumerate((wrap1, wrap2)):
        if w:
            d[:, j] = (d[:, j] + math.pi) % (2.0 * math.pi) - math.pi
    return d


def _unwrap(q: FloatArray, wrap1: bool, wrap2: bool) -> FloatArray:
    """Make a path on a wrapped axis continuous (no jump of a full turn between nodes)."""
    q = q.copy()
    for j, w in enumerate((wrap1, wrap2)):
        if w:
            q[:, j] = np.unwrap(q[:, j])
    return q


def _resample_joint(q: FloatArray, step: float) -> FloatArray:
    """Joint-linear samples between the nodes, at most ``step`` apart per joint."""
    seg = np.diff(q, axis=0)
    n = np.maximum(np.ceil(np.abs(seg).max(axis=1) / step).astype(int), 2)
    owner = np.repeat(np.arange(len(seg)), n)
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    frac = ((np.arange(owner.size) - first[owner]) / n[owner])[:, None]
    return np.concatenate([q[owner] + frac * seg[owner], q[-1:]])


PLANNER = JointAStarPlanner

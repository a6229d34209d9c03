"""Theta*: A* on the tip-space grid whose paths may leave the grid lines (any-angle).

When a node is expanded, each neighbour is first offered to the node's own parent: if the
straight segment from that parent to the neighbour is free (an exact test, sampled along the
segment), the neighbour hangs from the parent at the Euclidean distance, otherwise from the
node as in A*. The path is a chain of free segments between grid nodes, usually within a
fraction of a percent of the shortest; ``shortest`` goes on to pull it exactly taut.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import NDArray

from harness.core.scenario import Scenario
from planners import BudgetTracker, Found, NoPath
from planners.grid._freespace import FreeSpace, Grid
from planners.grid._graph import grid_graph
from planners.grid.shortest import TipGridPlanner

__all__ = ["PLANNER", "ThetaStarPlanner", "theta_star"]

FloatArray = NDArray[np.float64]
DEFAULT_RESOLUTION_CM = 0.5
LINE_OF_SIGHT_STEP_CM = 0.05


def theta_star(
    space: FreeSpace,
    grid: Grid,
    start: tuple[float, float],
    goal: tuple[float, float],
    *,
    planner: str,
    step_cm: float = LINE_OF_SIGHT_STEP_CM,
    tracker: BudgetTracker | None = None,
) -> tuple[FloatArray, int]:
    """Theta* from ``start`` to ``goal`` over the free nodes of ``grid`` (8-connected).

    Args:
        space: the free region (its ``checks`` count the tests).
        grid: its classified grid.
        start: the start tip point [cm].
        goal: the goal tip point [cm].
        planner: name for messages.
        step_cm: sample spacing of the line-of-sight tests [cm].
        tracker: the run's budget, judged after each expansion on ``space.checks`` and the
            expansions so far; None: no budget.

    Returns:
        (the path's vertices, shape (K, 2) [cm]; nodes expanded).

    Raises:
        NoPath: the start or goal sees no free node, or no route joins them; ``budget`` when
            ``tracker`` says a budget is spent.
    """
    graph = grid_graph(grid.free, (grid.resolution_cm,) * 2, connectivity=8)
    m = graph.matrix()
    n = graph.n_nodes
    pts = np.concatenate([grid.point(np.arange(n)), [start, goal]])
    s_node, g_node = n, n + 1
    radius = 2.5 * grid.resolution_cm
    adjacency: dict[int, NDArray[np.intp]] = {}
    for node, p, label in ((s_node, start, "start"), (g_node, goal, "goal")):
        near = grid.nearest_nodes(p, radius)
        ok = space.segments_free(np.repeat(np.asarray(p)[None], near.size, 0), pts[near], step_cm)
        if not ok.any():
            reason = "start_enclosed" if label == "start" else "goal_enclosed"
            raise NoPath(planner, reason, f"no free grid node within {radius:g} cm")
        adjacency[node] = near[ok]
    goal_near = set(adjacency[g_node].tolist())
    indptr, indices = m.indptr, m.indices
    gx, gy = goal
    px, py = pts[:, 0].tolist(), pts[:, 1].tolist()

    def neighbours(k: int) -> NDArray[np.intp]:
        if k in adjacency:
            return adjacency[k]
        nb = indices[indptr[k] : indptr[k + 1]]
        return np.append(nb, g_node) if k in goal_near else nb

    g = {s_node: 0.0}
    parent = {s_node: s_node}
    closed: set[int] = set()
    heap = [(math.hypot(px[s_node] - gx, py[s_node] - gy), s_node)]
    expanded = 0
    while heap:
        _, k = heapq.heappop(heap)
        if k in closed:
            continue
        closed.add(k)
        expanded += 1
        if tracker is not None:
            tracker.check(checks=space.checks, iterations=expanded)
        if k == g_node:
            chain = [k]
            while chain[-1] != s_node:
                chain.append(parent[chain[-1]])
            return pts[chain[::-1]], expanded
        nb = np.asarray([j for j in neighbours(k).tolist() if j not in closed], dtype=np.intp)
        if not nb.size:
            continue
        par = parent[k]
        sight = space.segments_free(np.repeat(pts[par][None], nb.size, 0), pts[nb], step_cm)
        for j, seen in zip(nb.tolist(), sight.tolist(), strict=True):
            src = par if seen else k
            cost = g[src] + math.hypot(px[j] - px[src], py[j] - py[src])
            if cost < g.get(j, math.inf):
                g[j] = cost
                parent[j] = src
                heapq.heappush(heap, (cost + math.hypot(px[j] - gx, py[j] - gy), j))
    raise NoPath(planner, "disconnected", "no route joins the start and the goal")


class ThetaStarPlanner(TipGridPlanner):
    """Theta* (any-angle A*) on the tip-space grid.

    Scenario inputs (``[planners.NAME]`` with ``kind = "theta_star"``), all optional:
    ``resolution_cm`` (grid spacing, default 0.5), ``safety_cm`` (clearance kept on top of
    ``[task] min_clearance_cm``, default 0.01), ``sample_step_cm`` (output spacing, 0.1);
    work budgets ``budget_checks`` (tip points classified) and ``budget_iterations`` (nodes
    expanded), judged after the grid and after every expansion. The grid is 8-connected.
    """

    kind = "theta_star"
    work_units = ("checks", "iterations")
    default_resolution_cm = DEFAULT_RESOLUTION_CM
    default_connectivity = 8
    connectivities = (8,)
    input_names = ("resolution_cm", "safety_cm", "sample_step_cm")

    def search(self, scenario: Scenario, tracker: BudgetTracker, *, seed: int) -> Found:
        """Search the grid; deterministic, so ``seed`` is unused.

        Raises:
            NoPath: no route (see :func:`theta_star`).
        """
        space = FreeSpace(scenario, scenario.min_clearance_cm + self.safety_cm)
        grid = Grid.build(space, self.resolution_cm)
        tracker.check(checks=space.checks)
        xy, expanded = theta_star(
            space, grid, scenario.start, scenario.goal, planner=self.name, tracker=tracker
        )
        return Found(
            lambda: self.sampled(xy),
            checks=space.checks,
            iterations=expanded,
            states=int(grid.free.sum()),
            extra={"vertices": float(len(xy))},
        )


PLANNER = ThetaStarPlanner

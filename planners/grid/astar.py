"""A* on the workspace map in tip space: a true A*, ranked by cost so far plus heuristic.

The graph is the 8-connected grid of free tip points (the acceptable region of the workspace
map, less the clearance margin); each move costs its Euclidean length and the heuristic is
the straight-line distance to the goal, which never overestimates, so the route is the
shortest on that graph. It is reported as found, without smoothing: the gap between it and
``shortest`` is the price of the grid.
"""

from __future__ import annotations

from harness.core.scenario import Scenario
from planners import BudgetTracker, Found
from planners.grid._freespace import FreeSpace, Grid
from planners.grid.shortest import TipGridPlanner, grid_route

__all__ = ["PLANNER", "AStarPlanner"]

DEFAULT_RESOLUTION_CM = 0.5


class AStarPlanner(TipGridPlanner):
    """A* on the tip-space grid.

    Scenario inputs (``[planners.NAME]`` with ``kind = "astar"``), all optional:
    ``resolution_cm`` (grid spacing, default 0.5), ``connectivity`` (8 or 16, default 8),
    ``safety_cm`` (clearance kept on top of ``[task] min_clearance_cm``, default 0.01),
    ``sample_step_cm`` (output sample spacing, default 0.1); work budgets
    ``budget_checks`` (tip points classified: the grid, then the segment tests) and
    ``budget_iterations`` (nodes expanded, summed over the lazy-validation rounds).
    """

    kind = "astar"
    work_units = ("checks", "iterations")
    default_resolution_cm = DEFAULT_RESOLUTION_CM
    default_connectivity = 8

    def search(self, scenario: Scenario, tracker: BudgetTracker, *, seed: int) -> Found:
        """Search the grid; deterministic, so ``seed`` is unused.

        The work budget is judged after the grid is classified and after the search, on the
        counted checks and expansions, so a run over it ends the same way on any machine.

        Raises:
            NoPath: no route on the grid.
        """
        space = FreeSpace(scenario, scenario.min_clearance_cm + self.safety_cm)
        grid = Grid.build(space, self.resolution_cm)
        tracker.check(checks=space.checks)
        route = grid_route(
            scenario,
            space,
            grid,
            planner=self.name,
            connectivity=self.connectivity,
            search="astar",
        )
        return Found(
            lambda: self.sampled(route.xy),
            checks=space.checks,
            iterations=route.expanded,
            states=route.nodes,
            extra={"graph_cost_cm": route.length_cm, "search_rounds": float(route.rounds)},
        )


PLANNER = AStarPlanner

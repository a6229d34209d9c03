"""A* on the workspace map in tip space: a true A*, ranked by cost so far plus heuristic.

The graph is the 8-connected grid of free tip points (the acceptable region of the workspace
map, less the clearance margin); each move costs its Euclidean length and the heuristic is
the straight-line distance to the goal, which never overestimates, so the route is the
shortest on that graph. It is reported as found, without smoothing: the gap between it and
``shortest`` is the price of the grid.
"""

from __future__ import annotations

import time
from typing import Any

from harness.fields import Fields
from harness.scenario import Scenario
from planners import NoPath, Planner, PlanStats, SampledPath, Solution
from planners.grid._freespace import FreeSpace, Grid
from planners.grid.shortest import DEFAULT_SAFETY_CM, DEFAULT_SAMPLE_STEP_CM, grid_route, resample

__all__ = ["PLANNER", "AStarPlanner"]

DEFAULT_RESOLUTION_CM = 0.5


class AStarPlanner(Planner):
    """A* on the tip-space grid.

    Scenario inputs (``[planners.NAME]`` with ``kind = "astar"``), all optional:
    ``resolution_cm`` (grid spacing, default 0.5), ``connectivity`` (8 or 16, default 8),
    ``safety_cm`` (clearance kept on top of ``[task] min_clearance_cm``, default 0.01),
    ``sample_step_cm`` (output sample spacing, default 0.1).
    """

    kind = "astar"

    def __init__(
        self,
        name: str,
        *,
        resolution_cm: float = DEFAULT_RESOLUTION_CM,
        connectivity: int = 8,
        safety_cm: float = DEFAULT_SAFETY_CM,
        sample_step_cm: float = DEFAULT_SAMPLE_STEP_CM,
    ) -> None:
        super().__init__(name)
        self.resolution_cm = resolution_cm
        self.connectivity = connectivity
        self.safety_cm = safety_cm
        self.sample_step_cm = sample_step_cm

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> AStarPlanner:
        """Read ``resolution_cm``, ``connectivity``, ``safety_cm`` and ``sample_step_cm``."""
        res = fields.number("resolution_cm", DEFAULT_RESOLUTION_CM, positive=True)
        conn = fields.integer("connectivity", 8)
        if conn not in (8, 16):
            fields.fail("connectivity", "must be 8 or 16", conn)
        safety = fields.number("safety_cm", DEFAULT_SAFETY_CM)
        if safety < 0.0:
            fields.fail("safety_cm", "must be >= 0 [cm]", safety)
        step = fields.number("sample_step_cm", DEFAULT_SAMPLE_STEP_CM, positive=True)
        return cls(
            name, resolution_cm=res, connectivity=conn, safety_cm=safety, sample_step_cm=step
        )

    def solve(self, scenario: Scenario, *, budget_s: float, seed: int) -> Solution:
        """Search the grid; deterministic, so ``seed`` is unused.

        Raises:
            NoPath: no route on the grid, or ``budget`` when the search outlasts ``budget_s``.
        """
        t0 = time.perf_counter()
        space = FreeSpace(scenario, scenario.min_clearance_cm + self.safety_cm)
        grid = Grid.build(space, self.resolution_cm)
        route = grid_route(
            scenario,
            space,
            grid,
            planner=self.name,
            connectivity=self.connectivity,
            search="astar",
        )
        elapsed = time.perf_counter() - t0
        if elapsed > budget_s:
            raise NoPath(self.name, "budget", f"took {elapsed:.3g} s of {budget_s:g} s")
        u, xy = resample(route.xy, self.sample_step_cm)
        stats = PlanStats(
            time_s=elapsed,
            iterations=route.expanded,
            states=route.nodes,
            collision_checks=space.checks,
            deterministic=True,
            extra={"graph_cost_cm": route.length_cm, "search_rounds": float(route.rounds)},
        )
        return Solution(SampledPath(u, xy), stats)

    def inputs(self) -> dict[str, Any]:
        """The grid resolution, connectivity, safety gap and output spacing."""
        return {
            "resolution_cm": self.resolution_cm,
            "connectivity": self.connectivity,
            "safety_cm": self.safety_cm,
            "sample_step_cm": self.sample_step_cm,
        }


PLANNER = AStarPlanner

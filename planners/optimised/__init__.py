"""Curves whose control points and weights are optimised for length under a clearance.

``bezier_opt`` and ``nurbs_opt`` (one module each) share :mod:`._planner`; the curve and its
derivatives are in :mod:`._model`, the constraints and the whole-curve certificate in
:mod:`._clearance`, the optimisers (SLSQP; PSO, GWO, WOA and the social spider optimiser from
mealpy; BOA from opytimizer) in :mod:`._optimise`. :data:`OPTIMIZERS` lists the ``optimizer``
choices, :data:`OPTIMIZER_SOURCES` says where each comes from. Each name here is imported
when first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planners.registry import lazy_exports

if TYPE_CHECKING:
    from planners.optimised._optimise import (
        METAHEURISTICS,
        OPTIMIZER_SOURCES,
        OPTIMIZERS,
        load_optimiser,
    )
    from planners.optimised._planner import OptimisedCurvePlanner, shortest_reference
    from planners.optimised.bezier_opt import bezier_planner
    from planners.optimised.nurbs_opt import nurbs_planner

__all__ = [
    "METAHEURISTICS",
    "OPTIMIZERS",
    "OPTIMIZER_SOURCES",
    "OptimisedCurvePlanner",
    "bezier_planner",
    "load_optimiser",
    "nurbs_planner",
    "shortest_reference",
]

_OPTIMISE = "planners.optimised._optimise"
_PLANNER = "planners.optimised._planner"
__getattr__ = lazy_exports(
    __name__,
    {
        "METAHEURISTICS": _OPTIMISE,
        "OPTIMIZERS": _OPTIMISE,
        "OPTIMIZER_SOURCES": _OPTIMISE,
        "OptimisedCurvePlanner": _PLANNER,
        "load_optimiser": _OPTIMISE,
        "shortest_reference": _PLANNER,
        "bezier_planner": "planners.optimised.bezier_opt",
        "nurbs_planner": "planners.optimised.nurbs_opt",
    },
)

"""Curves whose control points and weights are optimised for length under a clearance.

``bezier_opt`` and ``nurbs_opt`` (one module each) share :mod:`._planner`; the curve and its
derivatives are in :mod:`._model`, the constraints and the whole-curve certificate in
:mod:`._clearance`, the optimisers (SLSQP; PSO, GWO, WOA and the social spider optimiser from
mealpy; BOA from opytimizer) in :mod:`._optimise`. :data:`OPTIMIZERS` lists the ``optimizer``
choices, :data:`OPTIMIZER_SOURCES` says where each comes from.
"""

from planners.optimised._optimise import METAHEURISTICS, OPTIMIZER_SOURCES, OPTIMIZERS

__all__ = ["METAHEURISTICS", "OPTIMIZERS", "OPTIMIZER_SOURCES"]

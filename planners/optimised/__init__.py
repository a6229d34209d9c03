"""Curves whose control points and weights are optimised for length under a clearance.

``bezier_opt`` and ``nurbs_opt`` (one module each) share :mod:`._planner`; the curve and its
derivatives are in :mod:`._model`, the constraints and the whole-curve certificate in
:mod:`._clearance`, the optimisers (SLSQP, mealpy's metaheuristics) in :mod:`._optimise`.
:data:`OPTIMIZERS` lists the ``optimizer`` choices; :data:`BOA_MISSING` says why ``"boa"``,
the paper's butterfly optimiser, is refused.
"""

from planners.optimised._optimise import BOA_MISSING, METAHEURISTICS, OPTIMIZERS

__all__ = ["BOA_MISSING", "METAHEURISTICS", "OPTIMIZERS"]

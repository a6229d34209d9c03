"""Curve planners: the paper's rational Bezier and NURBS, and the straight line.

The rational B-spline core (:class:`RationalCurve` and its knot vectors) and the straight-line
planner are named here; each is imported when first used, so the line planner loads no scipy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planners.registry import lazy_exports

if TYPE_CHECKING:
    from planners.curves._rational import (
        RationalCurve,
        bezier_knots,
        open_uniform_knots,
        periodic_uniform_knots,
    )
    from planners.curves.line import StraightLinePlanner

__all__ = [
    "RationalCurve",
    "StraightLinePlanner",
    "bezier_knots",
    "open_uniform_knots",
    "periodic_uniform_knots",
]

_RATIONAL = "planners.curves._rational"
__getattr__ = lazy_exports(
    __name__,
    {
        "RationalCurve": _RATIONAL,
        "bezier_knots": _RATIONAL,
        "open_uniform_knots": _RATIONAL,
        "periodic_uniform_knots": _RATIONAL,
        "StraightLinePlanner": "planners.curves.line",
    },
)

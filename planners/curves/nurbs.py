"""The paper's NURBS planner (Eq. 15-18): a rational B-spline of any order and knot vector."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from planners.curves._planner import DEFAULT_SAMPLES, RationalCurvePlanner
from planners.curves._rational import RationalCurve, open_uniform_knots, periodic_uniform_knots

if TYPE_CHECKING:
    from harness.core.fields import Fields

__all__ = ["PLANNER", "NurbsPlanner"]

KNOT_RULES = {"open-uniform": open_uniform_knots, "periodic-uniform": periodic_uniform_knots}


class NurbsPlanner(RationalCurvePlanner):
    """NURBS curve sampled uniformly over its domain [t_(k-1), t_(n+1)].

    Scenario inputs (``[planners.NAME]`` with ``kind = "nurbs"``): ``control_points`` [cm],
    ``weights``, ``order`` (the paper's k = degree + 1), ``knot_vector`` (a list of n + k
    non-decreasing numbers, or "open-uniform" or "periodic-uniform"), and optional ``samples``
    (default 1001; the interior knots are sampled too). Only a clamped ("open") knot vector
    makes the curve start and end on the first and last control points; with another the path
    misses the start and is refused.
    """

    kind = "nurbs"

    def __init__(self, name: str, curve: RationalCurve, samples: int, knot_rule: str) -> None:
        super().__init__(name, curve, samples)
        self.knot_rule = knot_rule

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> NurbsPlanner:
        """Read ``control_points``, ``weights``, ``order``, ``knot_vector`` and ``samples``."""
        points = fields.points("control_points", min_count=2)
        weights = fields.numbers("weights")
        order = fields.integer("order", minimum=2)
        if order > len(points):
            fields.fail(
                "order",
                f"order {order} (degree {order - 1}) needs at least {order} control points, "
                f"there are {len(points)}",
                order,
            )
        samples = fields.samples("samples", DEFAULT_SAMPLES)
        raw = fields.raw("knot_vector")
        if isinstance(raw, str):
            if raw not in KNOT_RULES:
                fields.fail("knot_vector", f"unknown rule; known: {', '.join(KNOT_RULES)}", raw)
            knots = KNOT_RULES[raw](len(points), order)
            rule = raw
        else:
            knots = fields.numbers("knot_vector")
            rule = "explicit"
        curve = cls.read_curve(fields, points, weights, order - 1, knots)
        return cls(name, curve, samples, rule)

    @property
    def order(self) -> int:
        """The paper's order k = degree + 1."""
        return self.curve.degree + 1

    def layout_inputs(self) -> dict[str, Any]:
        """The order, the knot vector and the rule it came from."""
        return {
            "order": self.order,
            "knot_vector": self.curve.knots.tolist(),
            "knot_rule": self.knot_rule,
        }


PLANNER = NurbsPlanner

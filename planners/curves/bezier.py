"""The paper's rational Bezier planner (Eq. 10-14): one curve of degree n over n + 1 points."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from planners.curves._planner import DEFAULT_SAMPLES, RationalCurvePlanner
from planners.curves._rational import bezier_knots

if TYPE_CHECKING:
    from harness.core.fields import Fields

__all__ = ["PLANNER", "RationalBezierPlanner"]


class RationalBezierPlanner(RationalCurvePlanner):
    """Rational Bezier curve through its first and last control points, sampled uniformly in t.

    Scenario inputs (``[planners.NAME]`` with ``kind = "bezier"``): ``control_points`` [cm],
    ``weights`` (one each, >= 0, not all 0), optional ``degree`` (must equal the number of
    points minus one) and ``samples`` (number of t values in [0, 1], default 1001).
    """

    kind = "bezier"

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> RationalBezierPlanner:
        """Read ``control_points``, ``weights``, ``degree`` and ``samples``."""
        points = fields.points("control_points", min_count=2)
        weights = fields.numbers("weights")
        degree = fields.integer("degree", len(points) - 1, minimum=1)
        samples = fields.samples("samples", DEFAULT_SAMPLES)
        if degree != len(points) - 1:
            fields.fail(
                "degree",
                f"a Bezier curve over {len(points)} control points has degree {len(points) - 1}",
                degree,
            )
        curve = cls.read_curve(fields, points, weights, degree, bezier_knots(degree))
        return cls(name, curve, samples)

    def layout_inputs(self) -> dict[str, Any]:
        """The degree."""
        return {"degree": self.curve.degree}


PLANNER = RationalBezierPlanner

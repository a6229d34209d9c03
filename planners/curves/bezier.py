"""The paper's rational Bezier planner (Eq. 10-14): one curve of degree n over n + 1 points."""

from __future__ import annotations

from typing import Any

import numpy as np

from harness.core.errors import FieldError
from harness.core.fields import Fields
from harness.core.scenario import Scenario
from planners import Planner, SampledPath
from planners.curves._rational import RationalCurve, bezier_knots

__all__ = ["PLANNER", "RationalBezierPlanner"]

DEFAULT_SAMPLES = 1001


class RationalBezierPlanner(Planner):
    """Rational Bezier curve through its first and last control points, sampled uniformly in t.

    Scenario inputs (``[planners.NAME]`` with ``kind = "bezier"``): ``control_points`` [cm],
    ``weights`` (one each, >= 0, not all 0), optional ``degree`` (must equal the number of
    points minus one) and ``samples`` (number of t values in [0, 1], default 1001).
    """

    kind = "bezier"

    def __init__(self, name: str, curve: RationalCurve, samples: int) -> None:
        super().__init__(name)
        self.curve = curve
        self.samples = samples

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
        try:
            curve = RationalCurve(
                np.array(points), np.array(weights), degree, np.array(bezier_knots(degree))
            )
        except FieldError as e:
            fields.rethrow(e)
        return cls(name, curve, samples)

    def generate(self, scenario: Scenario) -> SampledPath:
        """Sample the curve at ``samples`` uniformly spaced t in [0, 1]."""
        u = np.linspace(0.0, 1.0, self.samples)
        return SampledPath(u, self.curve.evaluate(u))

    def inputs(self) -> dict[str, Any]:
        """Control points [cm], weights, degree and sample count."""
        return {
            "control_points_cm": self.curve.control_points.tolist(),
            "weights": self.curve.weights.tolist(),
            "degree": self.curve.degree,
            "samples": self.samples,
        }


PLANNER = RationalBezierPlanner

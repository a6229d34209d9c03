"""The planner behind ``bezier`` and ``nurbs``: one rational curve, sampled over its domain."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from harness.core.errors import FieldError
from planners import Planner, SampledPath
from planners.curves._rational import RationalCurve

if TYPE_CHECKING:
    from harness.core.fields import Fields
    from harness.core.scenario import Scenario

__all__ = ["DEFAULT_SAMPLES", "RationalCurvePlanner"]

DEFAULT_SAMPLES = 1001


class RationalCurvePlanner(Planner):
    """A rational curve given by its table, sampled uniformly over its domain.

    Subclasses read the layout (degree or order, knot vector) in :meth:`from_fields` and
    report it in :meth:`layout_inputs`.

    Attributes:
        curve: the curve.
        samples: uniformly spaced parameter values sampled over the domain.
    """

    def __init__(self, name: str, curve: RationalCurve, samples: int) -> None:
        super().__init__(name)
        self.curve = curve
        self.samples = samples

    @staticmethod
    def read_curve(
        fields: Fields,
        points: Sequence[tuple[float, float]],
        weights: Sequence[float],
        degree: int,
        knots: Sequence[float],
    ) -> RationalCurve:
        """The curve of the table's control points [cm], weights, degree and knot vector.

        Raises:
            ScenarioError: the curve is malformed, naming the file and the field.
        """
        try:
            return RationalCurve(np.array(points), np.array(weights), degree, np.array(knots))
        except FieldError as e:
            fields.rethrow(e)

    def generate(self, scenario: Scenario) -> SampledPath:
        """Sample the curve at ``samples`` uniformly spaced parameters over its domain, plus
        every interior knot.

        The knots are added so that a sharp corner at a repeated knot is a sample of its own
        (a Bezier curve has none).
        """
        lo, hi = self.curve.domain
        knots = self.curve.knots[(self.curve.knots > lo) & (self.curve.knots < hi)]
        u = np.union1d(np.linspace(lo, hi, self.samples), knots)
        return SampledPath(u, self.curve.evaluate(u))

    def layout_inputs(self) -> dict[str, Any]:
        """The layout's inputs: the degree, or the order and the knot vector."""
        raise NotImplementedError

    def inputs(self) -> dict[str, Any]:
        """Control points [cm], weights, the layout's inputs and the sample count."""
        return {
            "control_points_cm": self.curve.control_points.tolist(),
            "weights": self.curve.weights.tolist(),
            **self.layout_inputs(),
            "samples": self.samples,
        }

"""``bezier_opt``: a rational Bezier curve of a chosen degree, optimised for length."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from planners.optimised._model import CurveModel
from planners.optimised._optimise import METAHEURISTICS
from planners.optimised._planner import OptimisedCurvePlanner, ReferenceFn

if TYPE_CHECKING:
    from harness.core.fields import Fields
    from harness.core.scenario import Scenario

__all__ = ["PLANNER", "OptimisedBezierPlanner", "RandomisedBezierPlanner", "bezier_planner"]

DEFAULT_DEGREE = 6
#: Highest degree: 29 free control points, beyond which the Bernstein basis loses digits.
MAX_DEGREE = 30


class OptimisedBezierPlanner(OptimisedCurvePlanner):
    """A rational Bezier curve of ``degree`` (default 6, so 5 free control points).

    Scenario inputs (``[planners.NAME]`` with ``kind = "bezier_opt"``): ``degree`` (2 to 30)
    and the options of :class:`OptimisedCurvePlanner`.
    """

    kind = "bezier_opt"

    def __init__(
        self, name: str, *, degree: int, reference: ReferenceFn | None = None, **options: Any
    ) -> None:
        super().__init__(name, reference=reference, **options)
        self.degree = degree

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> OptimisedBezierPlanner:
        """Read ``degree`` and the common options."""
        degree = fields.integer("degree", DEFAULT_DEGREE, minimum=2, maximum=MAX_DEGREE)
        return bezier_planner(name, degree=degree, **cls.common_options(fields))

    def model(self, scenario: Scenario) -> CurveModel:
        """One Bezier segment from the start to the goal."""
        return CurveModel.bezier(scenario.start, scenario.goal, self.degree)

    def layout_inputs(self) -> dict[str, Any]:
        """The degree."""
        return {"degree": self.degree}


class RandomisedBezierPlanner(OptimisedBezierPlanner):
    """``bezier_opt`` with a metaheuristic: the curve depends on the seed."""

    deterministic = False


def bezier_planner(
    name: str, *, degree: int, optimizer: str, reference: ReferenceFn | None = None, **options: Any
) -> OptimisedBezierPlanner:
    """An optimised Bezier planner: randomised for a metaheuristic, deterministic for SLSQP."""
    cls = RandomisedBezierPlanner if optimizer in METAHEURISTICS else OptimisedBezierPlanner
    return cls(name, degree=degree, optimizer=optimizer, reference=reference, **options)


PLANNER = OptimisedBezierPlanner

"""``nurbs_opt``: a NURBS of a chosen order and number of control points, optimised for length."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from planners.optimised._model import CurveModel
from planners.optimised._optimise import METAHEURISTICS
from planners.optimised._planner import OptimisedCurvePlanner, ReferenceFn

if TYPE_CHECKING:
    from harness.core.fields import Fields
    from harness.core.scenario import Scenario

__all__ = ["PLANNER", "OptimisedNurbsPlanner", "RandomisedNurbsPlanner", "nurbs_planner"]

DEFAULT_ORDER = 4
DEFAULT_POINTS = 8
#: Highest order (degree 9) and most control points: far past any path of the paper's scenes.
MAX_ORDER = 10
MAX_POINTS = 100


class OptimisedNurbsPlanner(OptimisedCurvePlanner):
    """A NURBS of ``order`` (default 4, cubic) over ``control_points`` points (default 8).

    The knot vector is open uniform. Scenario inputs (``[planners.NAME]`` with
    ``kind = "nurbs_opt"``): ``order`` (2 to 10), ``control_points`` (a count, >= order,
    3 to 100) and the options of :class:`OptimisedCurvePlanner`.
    """

    kind = "nurbs_opt"

    def __init__(
        self,
        name: str,
        *,
        order: int,
        n_points: int,
        reference: ReferenceFn | None = None,
        **options: Any,
    ) -> None:
        super().__init__(name, reference=reference, **options)
        self.order = order
        self.n_points = n_points

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> OptimisedNurbsPlanner:
        """Read ``order``, ``control_points`` and the common options."""
        order = fields.integer("order", DEFAULT_ORDER, minimum=2, maximum=MAX_ORDER)
        n_points = fields.integer("control_points", DEFAULT_POINTS, minimum=3, maximum=MAX_POINTS)
        if n_points < order:
            fields.fail(
                "control_points",
                f"a NURBS of order {order} needs at least {order} control points",
                n_points,
            )
        return nurbs_planner(name, order=order, n_points=n_points, **cls.common_options(fields))

    def model(self, scenario: Scenario) -> CurveModel:
        """The NURBS layout with an open uniform knot vector."""
        return CurveModel.nurbs(scenario.start, scenario.goal, self.order, self.n_points)

    def layout_inputs(self) -> dict[str, Any]:
        """Order and number of control points."""
        return {"order": self.order, "control_points": self.n_points}


class RandomisedNurbsPlanner(OptimisedNurbsPlanner):
    """``nurbs_opt`` with a metaheuristic: the curve depends on the seed."""

    deterministic = False


def nurbs_planner(
    name: str,
    *,
    order: int,
    n_points: int,
    optimizer: str,
    reference: ReferenceFn | None = None,
    **options: Any,
) -> OptimisedNurbsPlanner:
    """An optimised NURBS planner: randomised for a metaheuristic, deterministic for SLSQP."""
    cls = RandomisedNurbsPlanner if optimizer in METAHEURISTICS else OptimisedNurbsPlanner
    return cls(
        name, order=order, n_points=n_points, optimizer=optimizer, reference=reference, **options
    )


PLANNER = OptimisedNurbsPlanner

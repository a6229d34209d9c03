"""A straight line from start to goal: the shortest path, and a baseline that ignores obstacles."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from planners import Planner, SampledPath

if TYPE_CHECKING:
    from harness.core.fields import Fields
    from harness.core.scenario import Scenario

__all__ = ["PLANNER", "StraightLinePlanner"]

DEFAULT_SAMPLES = 1001


class StraightLinePlanner(Planner):
    """The segment from the scenario's start to its goal, sampled uniformly.

    Scenario inputs (``[planners.NAME]`` with ``kind = "line"``): optional ``samples``
    (default 1001). It is refused, like any planner, when the segment leaves the acceptable
    area; the MuJoCo cross-check uses it unchecked as a path that collides on purpose.
    """

    kind = "line"
    input_names = ("samples",)

    def __init__(self, name: str, samples: int = DEFAULT_SAMPLES) -> None:
        super().__init__(name)
        self.samples = samples

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> StraightLinePlanner:
        """Read ``samples``."""
        return cls(name, fields.samples("samples", DEFAULT_SAMPLES))

    def generate(self, scenario: Scenario) -> SampledPath:
        """Sample the segment at ``samples`` evenly spaced points."""
        u = np.linspace(0.0, 1.0, self.samples)
        start, goal = np.asarray(scenario.start), np.asarray(scenario.goal)
        return SampledPath(u, start + u[:, None] * (goal - start))


PLANNER = StraightLinePlanner

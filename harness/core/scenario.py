"""The scenario types: the arm, the workspace bounds, start and goal, obstacles, planner inputs.

:mod:`harness.core.scenario_file` reads them from a TOML file.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness.core.drive import Drive
from harness.core.errors import FieldError, ScenarioError
from harness.core.geometry import Obstacle
from harness.core.kinematics import Arm

__all__ = [
    "SCENARIO_FORMAT",
    "PaperResult",
    "PlannerSpec",
    "Scenario",
    "WorkspaceBounds",
]

SCENARIO_FORMAT = 1


@dataclass(frozen=True)
class WorkspaceBounds:
    """The rectangle the workspace analysis covers.

    Attributes:
        x_range: (min, max) of x [cm].
        y_range: (min, max) of y [cm].
    """

    x_range: tuple[float, float] = (-50.0, 50.0)
    y_range: tuple[float, float] = (0.0, 50.0)

    def __post_init__(self) -> None:
        for name in ("x_range", "y_range"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise FieldError(name, "must be [min, max] with min < max [cm]", [lo, hi])

    def contains(self, x: float, y: float) -> bool:
        """Whether (x, y) [cm] lies inside the workspace rectangle (bounds included)."""
        return self.x_range[0] <= x <= self.x_range[1] and self.y_range[0] <= y <= self.y_range[1]


@dataclass(frozen=True)
class PaperResult:
    """One row of the paper's Table 3 for this scenario, to print beside ours.

    Attributes:
        length_cm: the published path length [cm].
        time_s: the published MATLAB time on unknown hardware [s].
    """

    length_cm: float
    time_s: float


@dataclass(frozen=True)
class PlannerSpec:
    """One ``[planners.NAME]`` table, kept as data until a planner is built from it.

    Attributes:
        name: the table's name, the planner's name in the scenario.
        kind: the planner kind it asks for (the ``kind`` key, or the name when absent).
        table: the table as TOML gave it, ``kind`` included.
    """

    name: str
    kind: str
    table: Mapping[str, Any]


@dataclass(frozen=True)
class Scenario:
    """Everything one planning problem needs; built by :func:`load_scenario`.

    Attributes:
        name: short identifier, used in result file names.
        description: one human sentence or two.
        arm: the arm and its limits.
        workspace: the analysed rectangle.
        start: start tip position (x, y) [cm].
        goal: goal tip position (x, y) [cm].
        obstacles: the static obstacles.
        planners: the planner tables by name (a name is a ``[planners.NAME]`` table), in
            file order; ``planners.build_planner(scenario, name)`` builds one.
        min_clearance_cm: the clearance every planner that honours a margin keeps from the
            obstacles, ``[task] min_clearance_cm`` (default 0) [cm].
        paper_case: which case of the paper this is, or "" when it is not the paper's.
        paper_note: what the paper does and does not publish for this case.
        paper_results: the paper's Table 3 values by planner name.
        source: the file it was read from, if any.
        digest: SHA-256 of the file's bytes, so a trajectory can tell if it changed.
        time_law: how a path is timed: "constant" (per-joint speed and acceleration limits,
            the default, as the paper's reproduction needs) or "torque" (each motor's
            speed-dependent pull-out torque over the safety factor, with the speed limits).
        drive: the motors and link masses of ``[arm] hardware`` (the shipped
            ``hw/steppers.toml`` by default): the torque check's and the torque law's inputs.
        generated: for a file written by the scenario generator (``harness.sweep.generator``), its
            ``[generated]`` table: family, parameters, whether a path exists, reference
            length; plain strings, numbers and booleans. Empty for a hand-made scenario.
    """

    name: str
    description: str
    arm: Arm
    workspace: WorkspaceBounds
    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    planners: Mapping[str, PlannerSpec] = field(default_factory=dict)
    min_clearance_cm: float = 0.0
    paper_case: str = ""
    paper_note: str = ""
    paper_results: Mapping[str, PaperResult] = field(default_factory=dict)
    source: Path | None = None
    digest: str = ""
    generated: Mapping[str, str | float | int | bool] = field(default_factory=dict)
    time_law: str = "constant"
    drive: Drive | None = None

    def planner(self, name: str) -> PlannerSpec:
        """The planner table called ``name``.

        Raises:
            ScenarioError: the scenario has no such planner; the message lists the ones it has.
        """
        try:
            return self.planners[name]
        except KeyError:
            known = ", ".join(self.planners) or "none"
            raise ScenarioError(
                self.source,
                f"planners.{name}",
                f"no such planner in this scenario; it has: {known}",
            ) from None

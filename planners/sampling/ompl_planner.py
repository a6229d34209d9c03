"""OMPL's sampling planners (RRT-Connect, RRT*, Informed RRT*, BIT*, PRM*) on our checker.

Scenario inputs (``[planners.NAME]`` with ``kind = "ompl"``):

- ``planner``: one of ``rrt_connect``, ``rrt_star``, ``informed_rrt_star``, ``bit_star``,
  ``prm_star`` (required);
- ``space``: ``"tip"`` (R^2 in the workspace, poses on the scenario's IK branch; default) or
  ``"joint"`` (the joint-limit box, either branch);
- ``simplify``: run OMPL's path simplifier after planning (default true);
- ``resolution_cm``: motion-validation step [cm] (default 0.1, from 0.001 to 10): the
  largest tip motion (tip space) or link-point motion (joint space) between two checked
  states;
- ``safety_cm``: clearance kept on top of ``[task] min_clearance_cm`` (0 to 10 cm; default 0.01, as
  ``shortest`` keeps), so that the timed trajectory, which cuts the samples' corners by
  micrometres, stays clear where a simplified path hugs an obstacle;
- plus the common ``budget_s``, ``seeds`` and ``budget_checks``: a work budget of state
  validity checks during planning (the simplifier's come after it, as its time does); with
  it a run for a seed ends on the same check whatever the load, so it repeats exactly.
  ``prm_star`` cannot take it (its solution thread cannot run a Python condition).

The path comes back sampled at most 0.25 cm apart at the tip (joint space: at any link
point), with joint angles ``q`` in joint space. No exact solution within the budget is
:class:`planners.NoPath` with reason ``"budget"``; an approximate solution is not a success.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from harness.core.kinematics import forward_kinematics
from planners import Planner, PlanStats, SampledPath, Solution
from planners.sampling._ompl_adapter import (
    ANYTIME,
    PLANNERS,
    SAMPLE_STEP_CM,
    SPACES,
    OmplRun,
    run_ompl,
    tip_length_cm,
    tip_path,
)

if TYPE_CHECKING:
    from harness.core.fields import Fields
    from harness.core.scenario import Scenario

__all__ = ["PLANNER", "OmplPlanner"]

DEFAULT_RESOLUTION_CM = 0.1
DEFAULT_SAFETY_CM = 0.01
#: Bounds on the motion-validation step [cm]: the finest checks a motion across the
#: paper's 112 cm workspace diagonal 112,000 times; the coarsest is a fifth of a link.
MIN_RESOLUTION_CM = 0.001
MAX_RESOLUTION_CM = 10.0
#: Largest extra clearance [cm]: half the paper's 20 cm link; more leaves no free space.
MAX_SAFETY_CM = 10.0


class OmplPlanner(Planner):
    """One OMPL planner in tip or joint space; randomised; anytime except RRT-Connect.

    Attributes:
        planner: the OMPL planner's key (see the module doc).
        space: "tip" or "joint".
        simplify: whether OMPL's path simplifier runs after planning.
        resolution_cm: motion-validation step [cm].
        safety_cm: clearance kept on top of the scenario's margin [cm].
    """

    kind = "ompl"
    deterministic = False
    work_units = ("checks",)
    input_names = ("planner", "space", "simplify", "resolution_cm", "safety_cm")

    def __init__(
        self,
        name: str,
        *,
        planner: str,
        space: str = "tip",
        simplify: bool = True,
        resolution_cm: float = DEFAULT_RESOLUTION_CM,
        safety_cm: float = DEFAULT_SAFETY_CM,
    ) -> None:
        super().__init__(name)
        if planner not in PLANNERS:
            raise ValueError(f"unknown OMPL planner {planner!r}; known: {', '.join(PLANNERS)}")
        if space not in SPACES:
            raise ValueError(f"unknown space {space!r}; known: {', '.join(SPACES)}")
        if not resolution_cm > 0.0:
            raise ValueError(f"resolution_cm must be positive (got {resolution_cm!r})")
        if not safety_cm >= 0.0:
            raise ValueError(f"safety_cm must be >= 0 (got {safety_cm!r})")
        self.planner = planner
        self.space = space
        self.simplify = simplify
        self.resolution_cm = float(resolution_cm)
        self.safety_cm = float(safety_cm)

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> OmplPlanner:
        """Read ``planner``, ``space``, ``simplify``, ``resolution_cm`` and ``safety_cm``."""
        planner = fields.string("planner")
        if planner not in PLANNERS:
            fields.fail("planner", f"unknown OMPL planner; known: {', '.join(PLANNERS)}", planner)
        space = fields.string("space", "tip")
        if space not in SPACES:
            fields.fail("space", f"unknown space; known: {', '.join(SPACES)}", space)
        safety = fields.number("safety_cm", DEFAULT_SAFETY_CM, maximum=MAX_SAFETY_CM)
        if safety < 0.0:
            fields.fail("safety_cm", "must be >= 0 [cm]", safety)
        resolution = fields.number(
            "resolution_cm", DEFAULT_RESOLUTION_CM, positive=True, maximum=MAX_RESOLUTION_CM
        )
        if resolution < MIN_RESOLUTION_CM:
            fields.fail("resolution_cm", f"must be at least {MIN_RESOLUTION_CM:g} [cm]", resolution)
        return cls(
            name,
            planner=planner,
            space=space,
            simplify=fields.boolean("simplify", True),
            resolution_cm=resolution,
            safety_cm=safety,
        )

    def accepted_work_units(self) -> tuple[str, ...]:
        """Checks, except for prm_star (see :func:`run_ompl`'s ``max_checks``)."""
        return () if self.planner == "prm_star" else self.work_units

    def solve(self, scenario: Scenario, *, budget_s: float, seed: int) -> Solution:
        """Plan with OMPL under ``budget_s`` [s] and the check budget (simplification after
        them) and ``seed``.

        ``stats.time_s`` is the time in OMPL's planner and simplifier; building the problem
        (and the kernels' one-time load) is left out. An anytime planner's ``stats.history``
        is (time since planning began [s], best tip length [cm]) after each slice, then the
        simplified path's at ``stats.time_s`` where simplification shortened it; its times
        are on the same clock as ``stats.time_s`` and never pass it.

        Raises:
            NoPath: reason "budget" when OMPL has no exact solution when the budget is spent:
                kind "work" when the check budget stopped it, else "time".
            ValueError: ``budget_s`` is not in (0, :data:`planners.MAX_BUDGET_S`].
        """
        tracker = self.track_budget(budget_s)
        max_checks = self.budget.checks if "checks" in self.accepted_work_units() else None
        run = run_ompl(
            scenario,
            planner=self.planner,
            space=self.space,
            resolution_cm=self.resolution_cm,
            budget_s=budget_s,
            seed=seed,
            simplify=self.simplify,
            safety_cm=self.safety_cm,
            max_checks=max_checks,
        )
        if not run.solved:
            kind = "work" if max_checks is not None and run.checks >= max_checks else "time"
            # A work-ended detail holds counts only, so that it repeats on any machine.
            after = f"{run.checks:,} checks" if kind == "work" else f"{run.solve_time_s:.3g} s"
            tracker.fail(
                kind,
                checks=run.checks,
                why=f"OMPL {self.planner} in {self.space} space has no exact solution after "
                f"{after} ({run.status})",
            )
        path, extra = self._sampled(scenario, run)
        history = run.history if self.planner in ANYTIME else ()
        final = (run.solve_time_s + run.simplification_time_s, tip_length_cm(path.xy))
        if history and run.simplification_time_s > 0.0 and final[1] < history[-1][1]:
            history = (*history, final)  # the simplified path is the run's result
        stats = PlanStats(
            time_s=run.solve_time_s + run.simplification_time_s,
            iterations=run.iterations,
            states=run.states,
            collision_checks=run.checks + run.simplification_checks,
            deterministic=False,
            history=history,
            extra=extra,
        )
        return Solution(path, stats)

    def _sampled(self, scenario: Scenario, run: OmplRun) -> tuple[SampledPath, dict[str, float]]:
        samples = tip_path(scenario, self.space, run.vertices, SAMPLE_STEP_CM)
        q = None
        if self.space == "joint":
            q = samples
            _, xy = forward_kinematics(scenario.arm, q)
        else:
            xy = samples
        u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        raw = tip_path(scenario, self.space, run.raw_vertices, SAMPLE_STEP_CM)
        if self.space == "joint":
            raw = forward_kinematics(scenario.arm, raw)[1]
        extra = {
            "solve_time_s": run.solve_time_s,
            "simplification_time_s": run.simplification_time_s,
            "simplification_checks": float(run.simplification_checks),
            "planning_checks": float(run.checks),
            "vertices": float(len(run.vertices)),
            "length_before_simplification_cm": tip_length_cm(raw),
            "resolution_cm": self.resolution_cm,
            "safety_cm": self.safety_cm,
        }
        if q is not None:
            extra["joint_length_rad"] = float(np.hypot(*np.diff(q, axis=0).T).sum())
        return SampledPath(u, xy, q), extra


PLANNER = OmplPlanner

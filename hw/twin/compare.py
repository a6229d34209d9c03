"""The executed motion against the plan: replayed in MuJoCo at every executed pose, compared
with the planned trajectory at every planned sample and every edge.

The arm takes exactly the poses after each edge, so posing MuJoCo's model at every one of
them covers the whole executed motion. Between two poses no point of the arm moves farther
than L = (l1 + l2)|dq1| + l2|dq2| (:func:`harness.core.certificate.link_displacement_bound`
for the joints turning by |dq1| and |dq2| the same way, the worst case of either sign), and
a clearance changes no faster than the points move, so along that move it stays above
(c_a + c_b - L) / 2 for the clearances c_a, c_b of the two poses: that bound, over every
move, says the motion between poses is clear too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harness.core.certificate import link_displacement_bound
from harness.core.kinematics import Arm, forward_kinematics
from harness.core.scenario import Scenario
from harness.core.trajectory import Trajectory
from harness.sim.model import ArmModel
from harness.sim.replay import KinematicReport, kinematic_replay
from hw.config import StepperConfig
from hw.pinlog import FloatArray, PinLog, run_start_us, timing_errors_us
from hw.plan import StepPlan
from hw.twin.decode import ExecutedMotion, executed_motion
from hw.twin.stepper import StepperReport, stepper_replay

__all__ = ["TwinReport", "compare", "micro_step_sweep_cm", "move_bound_cm"]


def move_bound_cm(arm: Arm, dq_rad: FloatArray) -> FloatArray:
    """Farthest any point of the arm moves when the joints turn by ``dq_rad`` [cm], whatever
    the signs: (l1 + l2)|dq1| + l2|dq2|.

    Args:
        arm: the arm (its link lengths).
        dq_rad: joint turns, shape (..., 2) [rad].

    Returns:
        The bound, shape (...) [cm].
    """
    link1, link2 = link_displacement_bound(arm, np.abs(dq_rad))
    return np.maximum(link1, link2)


def micro_step_sweep_cm(scenario: Scenario, config: StepperConfig) -> float:
    """Farthest any point of the arm moves between two consecutive executed poses [cm]:
    one micro-step of the shoulder and of the elbow together (:func:`move_bound_cm`)."""
    micro = np.array([1.0 / abs(ax.steps_per_rad) for ax in config.axes])
    return float(move_bound_cm(scenario.arm, micro))


@dataclass(frozen=True)
class TwinReport:
    """The executed motion against the plan, for one trajectory.

    Attributes:
        label: what ran (scenario / planner).
        motion: the executed motion.
        max_joint_difference_rad: largest |planned - executed| per joint, over every planned
            sample and every executed edge up to the end of the run, shape (2,) [rad].
        max_tip_difference_cm: largest planned-vs-executed tip distance there [cm].
        max_lag_s: largest |logged - planned| time of a STEP edge [s].
        joint_bound_rad: what the difference may be: one micro-step plus the peak joint speed
            times ``max_lag_s``, shape (2,) [rad].
        executed: MuJoCo and the geometric analysis at every executed pose.
        planned: the same at every planned sample.
        min_clearance_cm: smallest geometric clearance over the executed poses [cm] (inf
            without obstacles).
        min_between_cm: smallest lower bound of the clearance along the moves between
            consecutive poses (see the module docstring) [cm].
        sweep_cm: farthest a point of the arm moves between two executed poses [cm].
        complete: the run reached the planned end on both axes.
        stopped_q_rad: the final pose (where the arm stopped), shape (2,) [rad].
        stopped_clearance_cm: geometric clearance of that pose [cm].
        stepper: the stepper physics driven by the executed motion
            (:mod:`hw.twin.stepper`): lost steps, load angles, tracking error; None when the
            configuration has no hardware record.
    """

    label: str
    motion: ExecutedMotion
    max_joint_difference_rad: FloatArray
    max_tip_difference_cm: float
    max_lag_s: float
    joint_bound_rad: FloatArray
    executed: KinematicReport
    planned: KinematicReport
    min_clearance_cm: float
    min_between_cm: float
    sweep_cm: float
    complete: bool
    stopped_q_rad: FloatArray
    stopped_clearance_cm: float
    stepper: StepperReport | None = None

    @property
    def within_bound(self) -> bool:
        """The executed joints stay within a micro-step plus the timing error of the plan."""
        return bool(np.all(self.max_joint_difference_rad <= self.joint_bound_rad))

    @property
    def plan_collision_free(self) -> bool:
        """Neither MuJoCo nor the geometric analysis finds a contact on the plan."""
        return not (
            self.planned.mujoco_contact_samples.size or self.planned.geometric_contact_samples.size
        )

    @property
    def executed_collision_free(self) -> bool:
        """No contact at any executed pose, by either side, and the clearance exceeds the
        bound between poses is positive (so the motion between them is clear too)."""
        contacts = (
            self.executed.mujoco_contact_samples.size
            or self.executed.geometric_contact_samples.size
        )
        return not contacts and self.min_clearance_cm > 0 and self.min_between_cm > 0

    @property
    def steps_kept(self) -> bool:
        """The stepper physics loses no step (True when it did not run)."""
        return self.stepper is None or not self.stepper.lost_any

    @property
    def consistent(self) -> bool:
        """Executed motion collision-free wherever the plan is, within the bound, and no
        step lost in the stepper physics."""
        return (
            self.within_bound
            and self.steps_kept
            and (self.executed_collision_free or not self.plan_collision_free)
        )

    def summary(self) -> str:
        """A few lines for a person."""
        dq = self.max_joint_difference_rad
        bound = self.joint_bound_rad
        lines = [
            f"twin {self.label}: {self.motion.time_s.size} executed poses over "
            f"{self.motion.time_s[-1]:.3f} s",
            f"  largest planned-vs-executed difference: tip {self.max_tip_difference_cm:.4f} cm, "
            f"joints {dq[0]:.2e} / {dq[1]:.2e} rad (bound {bound[0]:.2e} / {bound[1]:.2e}: "
            f"one micro-step + timing), largest time lag {self.max_lag_s * 1e6:.1f} us",
            f"  contacts MuJoCo / geometric: executed {self.executed.mujoco_contact_samples.size}"
            f" / {self.executed.geometric_contact_samples.size} of {self.motion.time_s.size} "
            f"poses, planned {self.planned.mujoco_contact_samples.size} / "
            f"{self.planned.geometric_contact_samples.size}; MuJoCo vs geometric disagreements "
            f"{self.executed.disagreements.size}",
            f"  min clearance of the executed poses {self.min_clearance_cm:.3f} cm, between "
            f"poses at least {self.min_between_cm:.3f} cm (moves of up to {self.sweep_cm:.3f} "
            "cm): " + ("collision-free" if self.executed_collision_free else "NOT collision-free"),
        ]
        if self.stepper is not None:
            lines.append(self.stepper.summary())
        if not self.complete:
            q = self.stopped_q_rad
            free = "collision-free" if self.stopped_clearance_cm > 0 else "IN CONTACT"
            lines.append(
                f"  run cut short: the arm stopped at t = {self.motion.time_s[-1]:.3f} s, "
                f"q = ({q[0]:.4f}, {q[1]:.4f}) rad, clearance {self.stopped_clearance_cm:.3f} cm,"
                f" {free}"
            )
        lines.append(
            "  consistent with the plan" if self.consistent else "  NOT consistent with the plan"
        )
        return "\n".join(lines)


def _min_clearance(report: KinematicReport) -> FloatArray:
    c = report.geometric_clearance_cm
    if c.size == 0:
        return np.full(c.shape[0], np.inf)
    return c.min(axis=(1, 2))


def compare(
    trajectory: Trajectory,
    plan: StepPlan,
    pins: PinLog,
    config: StepperConfig,
    scenario: Scenario,
    arm_model: ArmModel,
) -> TwinReport:
    """Decode the pin log, replay it in MuJoCo and compare it with the planned trajectory.

    Args:
        trajectory: the planned trajectory (times [s], joint angles [rad]).
        plan: its step plan (the start positions and the planned STEP times).
        pins: the simulator's pin log of the run.
        config: the stepper configuration.
        scenario: the trajectory's scenario (obstacles, the arm).
        arm_model: the scenario's MuJoCo model (``harness.sim.model.build_model``).
    """
    start = (plan.axes[0].start_steps, plan.axes[1].start_steps)
    motion = executed_motion(pins, config, start, offset_us=run_start_us(plan, pins))
    end_steps = (plan.axes[0].end_steps, plan.axes[1].end_steps)
    complete = tuple(int(s) for s in motion.steps[-1]) == end_steps
    # Compare up to where the run went: all of it, or up to its last edge if cut short.
    t_end = trajectory.time_s[-1] if complete else motion.time_s[-1]
    t = np.union1d(trajectory.time_s[trajectory.time_s <= t_end], motion.time_s)
    t = t[t <= t_end]
    q_plan = np.column_stack(
        [np.interp(t, trajectory.time_s, trajectory.q_rad[:, j]) for j in (0, 1)]
    )
    q_exec = motion.at(t)
    dq = np.abs(q_plan - q_exec).max(axis=0)
    _, tip_plan = forward_kinematics(scenario.arm, q_plan)
    _, tip_exec = forward_kinematics(scenario.arm, q_exec)
    tip_cm = float(np.linalg.norm(tip_plan - tip_exec, axis=1).max())
    lag = max((float(np.abs(e).max()) for e in timing_errors_us(plan, pins) if e.size), default=0.0)
    lag *= 1e-6
    speed = np.abs(np.diff(trajectory.q_rad, axis=0) / np.diff(trajectory.time_s)[:, None]).max(
        axis=0
    )
    micro = np.array([1.0 / abs(ax.steps_per_rad) for ax in config.axes])
    executed = kinematic_replay(arm_model, scenario, motion.q_rad)
    planned = kinematic_replay(arm_model, scenario, trajectory.q_rad)
    clearance = _min_clearance(executed)
    move_cm = move_bound_cm(scenario.arm, np.diff(motion.q_rad, axis=0))
    between = (clearance[:-1] + clearance[1:] - move_cm) / 2.0
    stepper = None
    if config.drive is not None:
        stepper = stepper_replay(arm_model, config.drive, motion.time_s, motion.q_rad)
    return TwinReport(
        label=f"{trajectory.meta.get('scenario', '?')} / {trajectory.meta.get('planner', '?')}",
        motion=motion,
        max_joint_difference_rad=dq,
        max_tip_difference_cm=tip_cm,
        max_lag_s=lag,
        joint_bound_rad=micro + speed * lag,
        executed=executed,
        planned=planned,
        min_clearance_cm=float(clearance.min()),
        min_between_cm=float(between.min()) if between.size else float(clearance.min()),
        sweep_cm=micro_step_sweep_cm(scenario, config),
        complete=complete,
        stopped_q_rad=motion.q_rad[-1],
        stopped_clearance_cm=float(clearance[-1]),
        stepper=stepper,
    )

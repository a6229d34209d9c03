"""What ``hw.replay`` checks before anything moves.

Before a port is opened: the run's options make sense together, and the trajectory's motion
is certified against its scenario with the clearance the steppers need
(:func:`check_collision_free`; the stepper limits are checked by ``hw.plan``). Once the board
answers: it is idle, knows where the arm is and stands at the trajectory's start, or the
run is told how to get there (:func:`start_action`); a move there is collision-checked
before it is sent (:func:`approach_trajectory`). Every motion, the trajectory and any
approach move, must keep the hardware record's torque margin (:func:`check_torque`): a
stepper asked for more than its pull-out torque loses steps without a sign.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from harness.core.certificate import certify_joint_path, link_displacement_bound
from harness.core.collision import keeps_margin
from harness.core.errors import TrajectoryFileError
from harness.core.kinematics import Arm, forward_kinematics
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.core.torque import TorqueReport, torque_check
from harness.core.torque_law import TORQUE_LAW
from harness.core.trajectory import UNITS, Trajectory, trajectory_scenario
from hw.config import StepperConfig
from hw.errors import HardwareError
from hw.link import Status
from hw.plan import StepPlan, rest_to_rest
from hw.simulator import MAX_SPEED
from hw.stop import check_no_estop

if TYPE_CHECKING:
    from hw.twin.stepper import StepperReport

__all__ = [
    "STEP_TIMING_ERROR_S",
    "StartAction",
    "approach_trajectory",
    "check_collision_free",
    "check_run_options",
    "check_steps",
    "check_torque",
    "check_units",
    "execution_margin_cm",
    "link_lengths_of",
    "scenario_of",
    "start_action",
    "torque_limited",
]

DT_RTOL = 1e-6  # the samples' spacing against meta_json.dt_s, relative
FK_TOLERANCE_CM = 1e-6  # the tip path against the forward kinematics of the joint path

#: Timing error of a STEP pulse allowed on top of one micro-step [s] (the simulator measures
#: about 12 us; the firmware's limit is 20 us).
STEP_TIMING_ERROR_S = 20e-6
MAX_FAULT_RATE = 0.5  # --faults: a share of bytes below this


def check_run_options(
    *, sim: bool, simulated_here: bool, twin: bool, faults: float, sim_speed: float = 1.0
) -> None:
    """Refuse options that do not go together, before a port is opened.

    Args:
        sim: ``--sim`` was given.
        simulated_here: the run starts its own simulated UNO (``--sim`` and no port given
            by the caller), whose pin log the twin reads.
        twin: ``--twin`` was given.
        faults: ``--faults``, the share of bytes to damage.
        sim_speed: ``--sim-speed``, simulated time per wall-clock time.

    Raises:
        HardwareError: naming the option and what it needs.
    """
    if twin and not simulated_here:
        raise HardwareError("--twin needs --sim: it replays the simulated board's pin log")
    if faults and not sim:
        raise HardwareError("--faults needs --sim: faults are injected between host and simulator")
    if not 0.0 <= faults < MAX_FAULT_RATE:
        raise HardwareError(f"--faults must be a share of bytes in [0, 0.5) (got {faults})")
    if sim_speed != 1.0 and not simulated_here:
        raise HardwareError("--sim-speed needs --sim: only a simulated board's clock can run fast")
    if not 0.0 < sim_speed <= MAX_SPEED:
        raise HardwareError(f"--sim-speed must be in (0, {MAX_SPEED:g}] (got {sim_speed})")


def check_units(trajectory: Trajectory, path: Path) -> None:
    """Refuse a trajectory whose arrays are in other units than seconds, radians and cm, as
    far as the file says: ``meta_json.units`` (when given) must name exactly those, and the
    samples must be ``meta_json.dt_s`` apart (when given; times in milliseconds would be a
    thousand times slower). The tip path is checked against the joint path's forward
    kinematics where the scenario gives the arm (:func:`check_collision_free`).

    Raises:
        TrajectoryFileError: naming the file, the field and the value.
    """
    units = trajectory.meta.get("units")
    if units is not None:
        if not isinstance(units, dict):
            raise TrajectoryFileError(
                path, "meta_json.units", f"must map each array to its unit (got {units!r})"
            )
        for name, unit in units.items():
            if name in UNITS and unit != UNITS[name]:
                raise TrajectoryFileError(
                    path,
                    f"meta_json.units.{name}",
                    f"hw.replay reads {name} in {UNITS[name]!r} only (got {unit!r})",
                )
    dt_s = trajectory.meta.get("dt_s")
    if dt_s is None:
        return
    if isinstance(dt_s, bool) or not isinstance(dt_s, int | float) or not 0 < dt_s < np.inf:
        raise TrajectoryFileError(
            path,
            "meta_json.dt_s",
            f"must be the samples' spacing, a positive number [s] (got {dt_s!r})",
        )
    spacing = np.diff(trajectory.time_s)
    off = np.abs(spacing - dt_s)
    if off.max() > DT_RTOL * dt_s:
        i = int(np.argmax(off > DT_RTOL * dt_s))
        raise TrajectoryFileError(
            path,
            "time_s",
            f"samples {i} and {i + 1} are {spacing[i]:.6g} s apart, but meta_json.dt_s says "
            f"{dt_s:.6g} s: are the times in other units than seconds? (got a spacing of "
            f"{float(spacing[i])!r} s)",
        )


def _check_tip_path(trajectory: Trajectory, arm: Arm, path: Path) -> None:
    """The tip path must be the forward kinematics of the joint path: angles in degrees, or a
    tip in mm, show as a mismatch."""
    _, tip = forward_kinematics(arm, trajectory.q_rad)
    off = np.hypot(*(tip - trajectory.xy_cm).T)
    if off.max() > FK_TOLERANCE_CM:
        i = int(np.argmax(off > FK_TOLERANCE_CM))
        raise TrajectoryFileError(
            path,
            "xy_cm",
            f"sample {i} lies {off[i]:.4g} cm from the forward kinematics of q_rad "
            f"({tip[i, 0]:.4f}, {tip[i, 1]:.4f}) cm: are the angles in other units than "
            f"radians, or the tip in other units than cm? (got {trajectory.xy_cm[i].tolist()})",
        )


def execution_margin_cm(arm: Arm, config: StepperConfig) -> float:
    """How far [cm] any point of the arm may stray from the plan when the steppers run it.

    Each joint stands within half a micro-step of its planned angle (``hw.plan`` steps where
    the planned angle crosses a half-step), plus its peak speed times the pulse timing
    error; the displacement bound of :mod:`harness.core.certificate` turns that into a distance.
    A trajectory that keeps less clearance than this could touch an obstacle on the real arm
    even though its plan does not.
    """
    dq = np.array(
        [
            0.5 / abs(ax.steps_per_rad) + ax.max_velocity_rad_s * STEP_TIMING_ERROR_S
            for ax in config.axes
        ]
    )
    link1, link2 = link_displacement_bound(arm, dq)
    return float(max(link1, link2))


def check_collision_free(
    trajectory: Trajectory,
    *,
    allow_unchecked: bool,
    path: Path | None = None,
    config: StepperConfig | None = None,
) -> str:
    """Certify the motion of the trajectory against its scenario: samples and between them.

    Returns a line saying what was checked. Planned trajectories were certified when
    planned; this repeats it, so that a file from elsewhere (or a scenario edited since)
    cannot move the arm unchecked. With ``config``, the certified clearance must also cover
    :func:`execution_margin_cm`. The tip path must be the forward kinematics of the joint
    path on the scenario's arm.

    Raises:
        HardwareError: the motion touches an obstacle or breaks the scenario's joint limits,
            keeps less clearance than the steppers can hold, or the scenario file is missing
            and ``allow_unchecked`` is not set.
        TrajectoryFileError: the scenario named by the file is invalid or changed since, or
            the tip path is not the joint path's (other units).
    """
    source = trajectory.scenario_file
    if source is None or not source.is_file():
        if not allow_unchecked:
            raise HardwareError(
                f"the trajectory's scenario file ({source}) is missing, so its path cannot be "
                "collision-checked; give --unchecked to run it anyway"
            )
        return "NOT collision-checked (scenario missing, --unchecked given)"
    named = path if path is not None else Path("<trajectory>")
    scenario = trajectory_scenario(named, trajectory)
    _check_tip_path(trajectory, scenario.arm, named)
    cert = certify_joint_path(scenario.arm, scenario.obstacles, trajectory.q_rad)
    if not cert.ok:
        i = cert.first_bad_segment
        raise HardwareError(
            f"the motion at t = {trajectory.time_s[i]:.3f} s is not clear of {source.name}: "
            f"{cert.reason}; refusing"
        )
    if not scenario.obstacles:
        return f"collision-checked against {source.name} (no obstacles)"
    if config is not None:
        margin = execution_margin_cm(scenario.arm, config)
        if not keeps_margin(cert.min_clearance_cm, margin):
            raise HardwareError(
                f"the trajectory keeps only {cert.min_clearance_cm:.3f} cm from the obstacles "
                f"of {source.name}, but on the steppers the arm may stray up to {margin:.3f} cm "
                "from its plan (half a micro-step per joint plus the pulse timing), so it could "
                f"touch; plan it with [task] min_clearance_cm >= {margin:.2f}; refusing"
            )
    return (
        f"collision-checked against {source.name}, between samples too: min clearance "
        f"{cert.min_clearance_cm:.3f} cm"
    )


class StartAction(Enum):
    """How a run gets to the trajectory's start."""

    SET = "set"  # declare the position: the arm stands at the start (placed by hand)
    AT_START = "at start"  # the board's counters already stand there
    APPROACH = "approach"  # move there first (:func:`approach_trajectory`)


def link_lengths_of(trajectory: Trajectory) -> tuple[float, float]:
    """The link lengths that make the tip path the forward kinematics of the joint path,
    by least squares [cm]: the arm a trajectory was planned for, without its scenario."""
    q1, q12 = trajectory.q_rad[:, 0], trajectory.q_rad.sum(axis=1)
    a = np.concatenate(
        [np.column_stack([np.cos(q1), np.cos(q12)]), np.column_stack([np.sin(q1), np.sin(q12)])]
    )
    b = np.concatenate([trajectory.xy_cm[:, 0], trajectory.xy_cm[:, 1]])
    (l1, l2), *_ = np.linalg.lstsq(a, b, rcond=None)
    return float(l1), float(l2)


def torque_limited(trajectory: Trajectory) -> bool:
    """Whether the trajectory was timed by the torque law (``meta_json.time_law``): its
    accelerations are then held to the motors' torque (:func:`check_torque`, which every
    motion passes anyway) instead of the configuration's acceleration limits, which the law
    does not know."""
    return trajectory.meta.get("time_law") == TORQUE_LAW


def check_torque(
    trajectory: Trajectory, config: StepperConfig, *, arm: Arm | None = None
) -> TorqueReport:
    """The torque check of a motion against the configuration's motors (see
    :mod:`harness.core.torque`).

    Args:
        trajectory: the motion (times [s], joint angles [rad]).
        config: the stepper configuration and its hardware record.
        arm: the arm the motion runs on; without it, the arm of the trajectory's scenario,
            and without that (a missing scenario, ``--unchecked``) link lengths fitted to the
            trajectory's tip path (:func:`link_lengths_of`).

    Raises:
        HardwareError: the configuration has no hardware record, or a sample needs more than
            the motor's pull-out torque over the safety factor; names the joint, the time and
            both torques.
    """
    if config.drive is None:
        raise HardwareError(
            f"{config.source}: no motors or link masses, so the torques cannot be checked"
        )
    if arm is None:
        scenario = scenario_of(trajectory)
        arm = scenario.arm if scenario else Arm(link_lengths=link_lengths_of(trajectory))
    report = torque_check(config.drive, arm, trajectory.time_s, trajectory.q_rad)
    if not report.ok:
        raise HardwareError(f"{report.summary()}\n{report.refusal()}; refusing")
    return report


def scenario_of(trajectory: Trajectory) -> Scenario | None:
    """The scenario the trajectory names, or None when its file is missing."""
    source = trajectory.scenario_file
    return load_scenario(source) if source is not None and source.is_file() else None


def check_steps(
    config: StepperConfig, plan: StepPlan, scenario: Scenario | None
) -> StepperReport | None:
    """The missed-step prediction before a run: the plan's STEP times through the motors'
    torque-angle physics in MuJoCo (:func:`hw.twin.stepper.predict_run`), beside the torque
    check, which is quasi-static and does not see a rotor ringing on its magnetic spring.

    Args:
        config: the stepper configuration and its hardware record.
        plan: the run's step plan.
        scenario: the trajectory's scenario (:func:`scenario_of`); None: no model of the arm.

    Returns:
        The physics' report; None when it cannot run (no scenario, ``--unchecked``).

    Raises:
        HardwareError: a rotor slips (the steps are lost); names the joint and the load angle.
    """
    if config.drive is None or scenario is None:
        return None
    from hw.twin.stepper import predict_run  # MuJoCo loads here, not at start-up

    report = predict_run(plan, config.drive, scenario)
    if report.lost_any:
        joint = max(range(2), key=lambda j: report.max_load_angle_deg[j])
        name = config.drive.joints[joint].joint
        raise HardwareError(
            f"{report.summary().strip()}\nthe stepper physics predicts that the {name} motor "
            f"slips (load angle {report.max_load_angle_deg[joint]:.0f} electrical degrees, "
            f"{abs(report.lost_steps[joint])} full steps lost) although the torque check passes: "
            "slow the trajectory down or raise the safety factor; refusing"
        )
    return report


def start_action(
    status: Status, start_steps: tuple[int, int], *, set_start: bool, approach: bool
) -> StartAction:
    """Decide how the run gets to its start, or refuse.

    Args:
        status: the board's status once the session is open.
        start_steps: the trajectory's start (shoulder, elbow) [micro-steps].
        set_start: the arm stands at the start pose (``--set-start``, or a simulated arm).
        approach: a collision-checked move there is allowed (``--approach``, ``--home``).

    Raises:
        HardwareError: the board is busy, has an emergency stop latched, does not know where
            the arm is, or stands elsewhere and no approach is allowed; says what to do.
    """
    if status.state in ("running", "homing"):
        raise HardwareError(f"the board is {status.state}; wait or power-cycle it")
    check_no_estop(status)
    if set_start:
        return StartAction.SET
    if not status.position_known:
        raise HardwareError(
            f"the board does not know where the arm is ({status.describe()}): home it "
            "with python -m hw.home, or place the arm at the start pose by hand and use "
            "--set-start"
        )
    if status.position_steps == start_steps:
        return StartAction.AT_START
    if not approach:
        raise HardwareError(
            f"the board stands at {status.position_steps} steps, the trajectory starts at "
            f"{start_steps}: use --approach for a collision-checked move there, or place the "
            "arm at the start pose by hand and use --set-start"
        )
    return StartAction.APPROACH


def approach_trajectory(
    trajectory: Trajectory, config: StepperConfig, current_steps: tuple[int, int]
) -> Trajectory:
    """A rest-to-rest joint-space move from the board's position to the trajectory's start.

    Each joint follows a smooth cubic profile at 40% of its configured speed and
    acceleration. The move is checked against the scenario's obstacles with the geometric
    analysis before it is returned.

    Raises:
        HardwareError: the move would hit an obstacle or leave the joint limits.
    """
    q0 = np.array([s / ax.steps_per_rad for s, ax in zip(current_steps, config.axes, strict=True)])
    t, q = rest_to_rest(config, q0, trajectory.q_rad[0])
    source = trajectory.scenario_file
    if source is None or not source.is_file():
        raise HardwareError("cannot check the approach move: the trajectory's scenario is missing")
    scenario = load_scenario(source)
    cert = certify_joint_path(scenario.arm, scenario.obstacles, q)
    if not cert.ok:
        i = cert.first_bad_segment
        raise HardwareError(
            f"the approach move is not clear at {t[i]:.2f} s ({cert.reason}); move the arm "
            "near the start by hand and use --set-start"
        )
    _, tip = forward_kinematics(scenario.arm, q)
    return Trajectory(t, q, tip, {"planner": "approach"}, source)

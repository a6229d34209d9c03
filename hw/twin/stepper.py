"""Missed steps predicted in MuJoCo: each stepper's rotor follows its commanded micro-step angle
through the motor's torque-angle characteristic, in the arm's own MuJoCo model.

The model (:func:`harness.sim.model.build_model`) keeps its links and joints; its position
servos are switched off (gain and bias 0, ctrl 0) and each joint gets the motor's torque through
``qfrc_applied`` at every physics step::

    tau_j = G T(w) sin(N (phi_cmd - phi)),   phi = G theta_j,   w = |G theta_j'|

with ``G`` the drive's gear ratio, ``N`` the rotor's teeth (50 for a 1.8 degree motor: one
electrical cycle is 4 full steps), ``phi_cmd`` the motor angle the driver's current commands
(the STEP pulses counted so far, in micro-steps), ``phi`` the rotor's angle and ``T(w)`` the
pull-out torque at the rotor's speed (:meth:`harness.core.drive.StepperMotor.pullout_at`; the
holding torque at rest). ``N (phi_cmd - phi)`` is the load angle in electrical radians: the
rotor is stable while it stays within +-90 electrical degrees (one full step); beyond that the
torque falls as it lags further, and past 180 degrees it pulls towards the next stable point,
4 full steps on: that is a slip, and the steps are lost (the report counts both the final
offset and any excursion past 180 degrees; beyond 90 it warns). The hardware record
(``hw/steppers.toml``) supplies the links' masses, centres and inertias (set on the model),
the rotors' inertias (the joints' armature, reflected through the ratio) and the joints'
viscous and dry friction.

Contacts, joint limits and sensors are switched off: the kinematic replay
(:mod:`hw.twin.compare`) answers collisions; this answers whether the rotors keep up.

Time step: the stepper's stiffness ``N G^2 T_hold`` against the joint's inertia gives natural
frequencies of about 5 Hz (shoulder, arm stretched) and 17 Hz (elbow) with the shipped record.
The motor torque enters explicitly (``qfrc_applied``, from the state at the start of each
step), so the step must resolve the fastest of them: at :data:`DEFAULT_TIMESTEP_S` = 0.25 ms,
omega dt = 0.026, about 240 steps per period. The command itself moves by whole micro-steps
(90 / 16 = 5.6 electrical degrees each at 16 micro-steps). The oracle test (an independent ODE
integration) agrees to a small fraction of a degree of load angle. After the last commanded
step the physics runs :data:`DEFAULT_SETTLE_S` longer so that the rotors settle before the
final offset is read.

Left out: detent torque, mid-band resonance and its instability, the driver's current decay
and micro-step current shape (the sine is ideal), and back-EMF beyond what the pull-out curve
already says.
"""

from __future__ import annotations

import bisect
import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from harness.core.drive import Drive, JointDrive
from harness.core.scenario import Scenario
from harness.sim.model import ArmModel, build_model
from hw.plan import TICK_HZ, StepPlan
from hw.twin.decode import step_poses

__all__ = [
    "DEFAULT_SETTLE_S",
    "DEFAULT_TIMESTEP_S",
    "SLIP_LOAD_ANGLE_DEG",
    "STABLE_LOAD_ANGLE_DEG",
    "StepperReport",
    "commanded_from_plan",
    "predict_run",
    "pullout_function",
    "quantised_command",
    "stepper_model",
    "stepper_physics",
    "stepper_replay",
]

FloatArray = NDArray[np.float64]

#: Physics time step [s]; see the module docstring for why.
DEFAULT_TIMESTEP_S = 0.25e-3
#: Simulated time after the last commanded step [s].
DEFAULT_SETTLE_S = 0.3
#: Load angle beyond which the rotor has left its stable region [electrical degrees].
STABLE_LOAD_ANGLE_DEG = 90.0
#: Load angle beyond which the rotor has slipped: past the unstable point between two stable
#: ones, it is pulled towards the next, 4 full steps on [electrical degrees].
SLIP_LOAD_ANGLE_DEG = 180.0


@dataclass(frozen=True)
class StepperReport:
    """What the stepper physics says of one commanded motion.

    Attributes:
        lost_steps: per joint, the final offset between commanded and actual rotor angle,
            commanded minus actual, in whole electrical cycles (the rotor's stable points lie
            4 full steps apart; a load's steady lag below one full step is not a loss)
            [full steps of the motor]; 0 when it kept up.
        max_load_angle_deg: per joint, the largest |N (phi_cmd - phi)| [electrical degrees].
        max_tracking_error_rad: per joint, the largest |theta_cmd - theta| [joint rad].
        left_stable_region: per joint, whether the load angle ever went beyond 90 electrical
            degrees (a lag of one full step), where the torque starts to fall as the rotor
            lags further: a warning, since a transient load can carry the rotor past it and
            back without a step lost.
        slipped: per joint, whether the load angle ever went beyond 180 electrical degrees,
            past the unstable point: the rotor slipped towards another stable point, whatever
            the ringing did afterwards.
        duration_s: simulated time, the commanded motion plus the settling time [s].
        timestep_s: the physics time step [s].
        time_s: the physics steps' times, shape (K,) [s].
        q_cmd_rad: commanded joint angles then, shape (K, 2) [rad].
        q_rad: the joints' angles after each step, shape (K, 2) [rad].
    """

    lost_steps: tuple[int, int]
    max_load_angle_deg: tuple[float, float]
    max_tracking_error_rad: tuple[float, float]
    left_stable_region: tuple[bool, bool]
    slipped: tuple[bool, bool]
    duration_s: float
    timestep_s: float
    time_s: FloatArray
    q_cmd_rad: FloatArray
    q_rad: FloatArray

    @property
    def lost_any(self) -> bool:
        """Whether a rotor lost steps (it ended at another stable point) or slipped on either
        joint."""
        return any(s != 0 for s in self.lost_steps) or any(self.slipped)

    def summary(self) -> str:
        """Two lines for a person."""
        s, e = self.lost_steps
        a, b = self.max_load_angle_deg
        t1, t2 = self.max_tracking_error_rad
        verdict = "STEPS LOST" if self.lost_any else "no step lost"
        if not self.lost_any and any(self.left_stable_region):
            verdict += " (a rotor lagged beyond one full step and came back)"
        return (
            f"  stepper physics over {self.duration_s:.3f} s (dt {self.timestep_s * 1e3:g} ms): "
            f"lost full steps {s} / {e}, largest load angle {a:.1f} / {b:.1f} electrical deg, "
            f"largest tracking error {t1:.2e} / {t2:.2e} rad: {verdict}"
        )


def pullout_function(joint: JointDrive) -> Callable[[float], float]:
    """The joint's pull-out torque at a joint speed, as a plain float function, for the
    physics loop: ``G x pullout_at(full-step rate)`` [N m] at |joint speed| [rad/s]; the same
    curve as :meth:`harness.core.drive.JointDrive.available_torque_nm`."""
    motor = joint.motor
    xs = list(motor.pullout_rate_hz)
    ys = list(motor.pullout_torque_nm)
    if xs[0] > 0.0:
        xs.insert(0, 0.0)
        ys.insert(0, motor.holding_torque_nm)
    g = joint.gear_ratio
    full = joint.full_step_rad  # joint rad per full step
    last = xs[-1]

    def torque(speed_rad_s: float) -> float:
        rate = abs(speed_rad_s) / full
        if rate > last:
            return 0.0
        if rate <= xs[0]:
            return g * ys[0]
        i = bisect.bisect_right(xs, rate)
        if i >= len(xs):
            return g * ys[-1]
        x0, x1 = xs[i - 1], xs[i]
        return g * (ys[i - 1] + (ys[i] - ys[i - 1]) * (rate - x0) / (x1 - x0))

    return torque


def stepper_model(arm_model: ArmModel, drive: Drive, timestep_s: float) -> mujoco.MjModel:
    """A copy of the scenario's MuJoCo model with the hardware record's masses, rotor inertias
    and friction, its servos off, and contacts, joint limits and sensors disabled.

    Args:
        arm_model: the scenario's model (``harness.sim.model.build_model``); left unchanged.
        drive: the hardware record's drive and links.
        timestep_s: the physics time step [s].
    """
    m = copy.deepcopy(arm_model.model)
    m.opt.timestep = timestep_s
    m.opt.disableflags |= (
        mujoco.mjtDisableBit.mjDSBL_CONTACT
        | mujoco.mjtDisableBit.mjDSBL_LIMIT
        | mujoco.mjtDisableBit.mjDSBL_SENSOR
    )
    m.actuator_gainprm[:] = 0.0
    m.actuator_biasprm[:] = 0.0
    for name, link in zip(("link1", "link2"), drive.links, strict=True):
        b = m.body(name).id
        m.body_mass[b] = link.mass_kg
        m.body_ipos[b] = [link.com_m, 0.0, 0.0]
        m.body_inertia[b, 2] = link.inertia_kgm2
    for j, jd in enumerate(drive.joints):
        m.dof_armature[j] = jd.reflected_inertia_kgm2
        m.dof_damping[j] = jd.damping_nms
        m.dof_frictionloss[j] = jd.coulomb_nm
    return m


def stepper_physics(
    arm_model: ArmModel,
    drive: Drive,
    command: Callable[[FloatArray], FloatArray],
    motion_s: float,
    *,
    settle_s: float = DEFAULT_SETTLE_S,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    external_nm: tuple[float, float] = (0.0, 0.0),
) -> StepperReport:
    """Run the stepper physics under a commanded joint motion.

    The arm starts at rest at the commanded pose of t = 0, rotors aligned with their
    commanded angles.

    Args:
        arm_model: the scenario's MuJoCo model (left unchanged).
        drive: the motors, drives and links (the hardware record).
        command: commanded joint angles at times ``t`` (shape (T,) [s]) -> (T, 2) [rad],
            held between micro-steps (e.g. :meth:`hw.twin.decode.ExecutedMotion.at`).
        motion_s: time of the last commanded step [s]; the physics runs ``settle_s`` beyond.
        settle_s: settling time after it [s].
        timestep_s: the physics time step [s].
        external_nm: a constant torque applied at each joint besides the motor's [N m] (a
            known load, for tests).
    """
    if not (timestep_s > 0.0 and settle_s >= 0.0 and motion_s >= 0.0):
        raise ValueError("need timestep_s > 0, settle_s >= 0 and motion_s >= 0")
    m = stepper_model(arm_model, drive, timestep_s)
    d = mujoco.MjData(m)
    steps = math.ceil((motion_s + settle_s) / timestep_s - 1e-9)
    t: FloatArray = np.arange(steps + 1, dtype=np.float64) * timestep_s
    q_cmd: FloatArray = np.asarray(command(t), dtype=np.float64)
    # The torque of each step acts over [t_k, t_k + dt): the command at t_k drives it.
    n = [jd.motor.rotor_teeth * jd.gear_ratio for jd in drive.joints]  # electrical rad / rad
    pull = [pullout_function(jd) for jd in drive.joints]
    n0, n1 = n
    p0, p1 = pull
    e0, e1 = external_nm
    d.qpos[:2] = q_cmd[0]
    d.qvel[:] = 0.0
    d.ctrl[:] = 0.0
    qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_applied
    cmd = q_cmd[:-1].tolist()
    out = np.empty((steps, 2))
    sin = math.sin
    step = mujoco.mj_step
    for k in range(steps):
        c0, c1 = cmd[k]
        a0, a1 = float(qpos[0]), float(qpos[1])
        qfrc[0] = p0(float(qvel[0])) * sin(n0 * (c0 - a0)) + e0
        qfrc[1] = p1(float(qvel[1])) * sin(n1 * (c1 - a1)) + e1
        step(m, d)
        out[k] = qpos[:2]
    # Compare each pose after a step with the command that drove the step.
    q_c = q_cmd[:-1]
    err = q_c - out
    load = np.abs(err * np.array(n)) * (180.0 / math.pi)
    # Stable points lie one electrical cycle (4 full steps) apart: the final offset in whole
    # cycles is what was lost; the rest is the load angle the last load holds.
    final = (4 * np.rint(err[-1] * np.array(n) / (2.0 * math.pi))).astype(int)
    peak_load = load.max(axis=0) if steps else np.zeros(2)
    peak_err = np.abs(err).max(axis=0) if steps else np.zeros(2)
    left = peak_load > STABLE_LOAD_ANGLE_DEG
    slip = peak_load > SLIP_LOAD_ANGLE_DEG
    return StepperReport(
        lost_steps=(int(final[0]), int(final[1])) if steps else (0, 0),
        max_load_angle_deg=(float(peak_load[0]), float(peak_load[1])),
        max_tracking_error_rad=(float(peak_err[0]), float(peak_err[1])),
        left_stable_region=(bool(left[0]), bool(left[1])),
        slipped=(bool(slip[0]), bool(slip[1])),
        duration_s=steps * timestep_s,
        timestep_s=timestep_s,
        time_s=t[1:],
        q_cmd_rad=q_c,
        q_rad=out,
    )


def stepper_replay(
    arm_model: ArmModel,
    drive: Drive,
    motion_time_s: FloatArray,
    motion_q_rad: FloatArray,
    *,
    settle_s: float = DEFAULT_SETTLE_S,
    timestep_s: float = DEFAULT_TIMESTEP_S,
) -> StepperReport:
    """The stepper physics driven by a motion that holds its pose between instants: the
    firmware's own pulses (:class:`hw.twin.decode.ExecutedMotion`'s ``time_s`` and ``q_rad``)
    or :func:`commanded_from_plan`.

    Args:
        arm_model: the scenario's MuJoCo model.
        drive: the hardware record's drive.
        motion_time_s: instants the commanded pose changes, increasing, shape (E,) [s].
        motion_q_rad: the pose from each instant on, shape (E, 2) [rad].
        settle_s: settling time after the last instant [s].
        timestep_s: the physics time step [s].
    """
    times = np.asarray(motion_time_s, dtype=float)
    poses = np.asarray(motion_q_rad, dtype=float)

    def command(t: FloatArray) -> FloatArray:
        k = np.searchsorted(times, t, side="right") - 1
        return poses[np.clip(k, 0, None)]

    return stepper_physics(
        arm_model, drive, command, float(max(times[-1], 0.0)),
        settle_s=settle_s, timestep_s=timestep_s,
    )  # fmt: skip


def predict_run(plan: StepPlan, drive: Drive, scenario: Scenario) -> StepperReport:
    """The stepper physics of a step plan before it runs: its planned STEP times (as the
    firmware steps them, :func:`commanded_from_plan`) drive the rotors in the scenario's
    MuJoCo model, built with the drive's masses and rotor inertias.

    Args:
        plan: the step plan (``hw.plan.plan_steps``).
        drive: the hardware record's drive the run uses.
        scenario: the trajectory's scenario (the arm's link lengths).
    """
    model = build_model(scenario, drive=drive)
    return stepper_replay(model, drive, *commanded_from_plan(plan))


def commanded_from_plan(plan: StepPlan) -> tuple[FloatArray, FloatArray]:
    """The commanded motion of a step plan, as the firmware would step it on time: the
    instants of its planned STEP pulses and the joint angles from each on.

    Returns:
        (time_s, q_rad): shape (E,) [s] starting at 0, and (E, 2) [rad].
    """
    time_s, steps = step_poses(
        (plan.axes[0].step_ticks / TICK_HZ, plan.axes[1].step_ticks / TICK_HZ),
        (plan.axes[0].step_dirs, plan.axes[1].step_dirs),
        (plan.axes[0].start_steps, plan.axes[1].start_steps),
    )
    per_rad = np.array([ax.config.steps_per_rad for ax in plan.axes])
    return time_s, steps / per_rad


def quantised_command(
    drive: Drive, time_s: FloatArray, q_rad: FloatArray
) -> Callable[[FloatArray], FloatArray]:
    """A sampled joint motion as a driver would command it: linear between samples, rounded
    to the nearest micro-step of each joint (no step-rate or feed limits; for motions the
    firmware's configuration would refuse, such as deliberately too fast ones).

    Args:
        drive: the drives (each joint's micro-step).
        time_s: sample times, increasing, shape (N,) [s].
        q_rad: joint angles, shape (N, 2) [rad].
    """
    ts = np.asarray(time_s, dtype=float)
    qs = np.asarray(q_rad, dtype=float)
    micro = np.array([jd.full_step_rad / jd.microsteps for jd in drive.joints])

    def command(t: FloatArray) -> FloatArray:
        q = np.column_stack([np.interp(t, ts, qs[:, j]) for j in (0, 1)])
        return np.rint(q / micro) * micro

    return command

"""The arm as built: each joint's stepper motor and drive, and the links' masses, read from the
hardware record (``hw/steppers.toml``), the one source for the MuJoCo model's inertias, the
torque check and the torque-limited time law.

A stepper's pull-out torque falls with its step rate; the datasheet gives it as points at a
stated supply voltage and driver current, and :meth:`StepperMotor.pullout_at`
interpolates them linearly. Below the first point the curve runs straight from the holding
torque at rest; above the last point the motor is taken to have no torque (the datasheet says
nothing there, so nothing is promised). Units are SI: N m, kg, kg m^2, metres; step rates in
full steps per second of the motor shaft.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from harness.core.dynamics import ArmDynamics
from harness.core.errors import InputFileError
from harness.core.fields import Fields, read_toml_file

__all__ = [
    "DEFAULT_HARDWARE",
    "DEFAULT_SAFETY_FACTOR",
    "HARDWARE_FORMAT",
    "JOINTS",
    "Drive",
    "DriveFileError",
    "JointDrive",
    "LinkMass",
    "StepperMotor",
    "load_drive",
    "parse_drive",
]

FloatArray = NDArray[np.float64]

#: The shipped hardware record: the stepper configuration, its motors and the links.
DEFAULT_HARDWARE = Path(__file__).resolve().parents[2] / "hw" / "steppers.toml"
#: Pull-out torque over required torque that every motion keeps unless the record says else.
DEFAULT_SAFETY_FACTOR = 1.5
JOINTS = ("shoulder", "elbow")
LINKS = ("link1", "link2")


class DriveFileError(InputFileError):
    """The hardware record is unreadable or a field in it is invalid."""


@dataclass(frozen=True)
class StepperMotor:
    """One hybrid stepper motor, as its datasheet gives it.

    Attributes:
        name: the record's key for it (``[motors.NAME]``).
        model: maker and part number.
        step_angle_deg: full-step angle [deg]; 1.8 for a 200-step motor.
        holding_torque_nm: torque at rest, both phases at rated current [N m].
        rotor_inertia_kgm2: rotor inertia [kg m^2].
        detent_torque_nm: unpowered cogging torque [N m].
        rated_current_a: rated phase current [A].
        mass_kg: the motor's mass [kg].
        supply_v: supply voltage of the pull-out curve [V].
        drive_current_a: driver current setting of the pull-out curve [A].
        pullout_rate_hz: the curve's step rates, increasing [full steps/s].
        pullout_torque_nm: pull-out torque at those rates [N m].
        source: where the numbers come from.
        assumed: the fields that are assumed rather than read from the source.
    """

    name: str
    model: str
    step_angle_deg: float
    holding_torque_nm: float
    rotor_inertia_kgm2: float
    detent_torque_nm: float
    rated_current_a: float
    mass_kg: float
    supply_v: float
    drive_current_a: float
    pullout_rate_hz: tuple[float, ...]
    pullout_torque_nm: tuple[float, ...]
    source: str = ""
    assumed: tuple[str, ...] = ()

    @property
    def full_steps_per_rev(self) -> float:
        """Full steps per revolution of the shaft."""
        return 360.0 / self.step_angle_deg

    @property
    def rotor_teeth(self) -> float:
        """Electrical cycles per revolution (4 full steps each): 50 for a 1.8 degree motor."""
        return self.full_steps_per_rev / 4.0

    def pullout_at(self, full_step_rate_hz: FloatArray | float) -> FloatArray:
        """Pull-out torque at a step rate (its magnitude) [N m]; 0 above the curve's last rate."""
        rate = np.abs(np.asarray(full_step_rate_hz, dtype=float))
        xs = np.array(self.pullout_rate_hz)
        ys = np.array(self.pullout_torque_nm)
        if xs[0] > 0.0:
            xs = np.concatenate([[0.0], xs])
            ys = np.concatenate([[self.holding_torque_nm], ys])
        out: FloatArray = np.where(rate <= xs[-1], np.interp(rate, xs, ys), 0.0)
        return out


@dataclass(frozen=True)
class JointDrive:
    """A joint's motor and what lies between it and the joint.

    Attributes:
        joint: "shoulder" or "elbow".
        motor: the motor.
        gear_ratio: motor revolutions per joint revolution (a gearbox or belt, 1 direct).
        microsteps: the driver's micro-steps per full step.
        damping_nms: viscous friction at the joint [N m s/rad].
        coulomb_nm: dry friction at the joint [N m].
        max_step_rate_hz: the step pulse rate limit of the stepper configuration
            [micro-steps/s]; inf when none is set.
    """

    joint: str
    motor: StepperMotor
    gear_ratio: float = 1.0
    microsteps: int = 16
    damping_nms: float = 0.0
    coulomb_nm: float = 0.0
    max_step_rate_hz: float = math.inf

    @property
    def step_rate_speed_rad_s(self) -> float:
        """The joint speed at ``max_step_rate_hz`` [rad/s]."""
        return self.max_step_rate_hz * self.full_step_rad / self.microsteps

    @property
    def reflected_inertia_kgm2(self) -> float:
        """The rotor's inertia as the joint feels it: rotor inertia x ratio^2 [kg m^2]."""
        return self.motor.rotor_inertia_kgm2 * self.gear_ratio**2

    @property
    def holding_torque_nm(self) -> float:
        """Holding torque at the joint [N m]."""
        return self.motor.holding_torque_nm * self.gear_ratio

    @property
    def full_step_rad(self) -> float:
        """One full step of the motor, as a joint angle [rad]."""
        return 2.0 * math.pi / (self.motor.full_steps_per_rev * self.gear_ratio)

    def full_step_rate_hz(self, joint_speed_rad_s: FloatArray | float) -> FloatArray:
        """The motor's full-step rate at a joint speed, its magnitude [full steps/s]."""
        return np.abs(np.asarray(joint_speed_rad_s, dtype=float)) / self.full_step_rad

    def available_torque_nm(self, joint_speed_rad_s: FloatArray | float) -> FloatArray:
        """Pull-out torque at the joint at a joint speed [N m]."""
        rate = self.full_step_rate_hz(joint_speed_rad_s)
        out: FloatArray = self.gear_ratio * self.motor.pullout_at(rate)
        return out

    @property
    def top_speed_rad_s(self) -> float:
        """The joint speed of the pull-out curve's last point [rad/s]: above it the record
        promises no torque."""
        return self.motor.pullout_rate_hz[-1] * self.full_step_rad


@dataclass(frozen=True)
class LinkMass:
    """One link's mass properties, as the arm is built.

    Attributes:
        mass_kg: everything the link carries (the elbow motor rides on link 1) [kg].
        com_m: its centre of mass, along the link from its joint [m].
        inertia_kgm2: moment of inertia about the vertical axis through that centre [kg m^2].
        source: where the numbers come from.
        measured: whether they were measured on the arm (False: assumed or estimated).
    """

    mass_kg: float
    com_m: float
    inertia_kgm2: float
    source: str = ""
    measured: bool = False


@dataclass(frozen=True)
class Drive:
    """Both joints' drives, the links' masses and the torque margin every motion keeps.

    Attributes:
        joints: (shoulder, elbow).
        links: (link 1, link 2).
        safety_factor: pull-out torque over required torque that a motion must keep.
        source: the file it was read from, if any.
    """

    joints: tuple[JointDrive, JointDrive]
    links: tuple[LinkMass, LinkMass]
    safety_factor: float = DEFAULT_SAFETY_FACTOR
    source: Path | None = None

    def dynamics(self, l1_m: float) -> ArmDynamics:
        """The arm's dynamic parameters with a first link ``l1_m`` long [m]."""
        (a, b), (s, e) = self.links, self.joints
        return ArmDynamics(
            l1_m=l1_m,
            m1_kg=a.mass_kg,
            m2_kg=b.mass_kg,
            c1_m=a.com_m,
            c2_m=b.com_m,
            i1_kgm2=a.inertia_kgm2,
            i2_kgm2=b.inertia_kgm2,
            armature_kgm2=(s.reflected_inertia_kgm2, e.reflected_inertia_kgm2),
            damping_nms=(s.damping_nms, e.damping_nms),
            coulomb_nm=(s.coulomb_nm, e.coulomb_nm),
        )


def _motor(f: Fields, name: str) -> StepperMotor:
    step = f.number("step_angle_deg", positive=True, maximum=90.0)
    spr = 360.0 / step
    if abs(spr - round(spr)) > 1e-9 or round(spr) % 4:
        f.fail("step_angle_deg", "must divide a turn into a multiple of 4 full steps", step)
    holding = f.number("holding_torque_nm", positive=True)
    rates = f.numbers("pullout_rate_hz")
    torques = f.numbers("pullout_torque_nm")
    if len(rates) < 2:
        f.fail("pullout_rate_hz", "needs at least 2 points of the pull-out curve", list(rates))
    if len(torques) != len(rates):
        f.fail(
            "pullout_torque_nm",
            f"needs one torque per rate of pullout_rate_hz ({len(rates)})",
            list(torques),
        )
    if rates[0] < 0.0 or any(b <= a for a, b in itertools.pairwise(rates)):
        f.fail("pullout_rate_hz", "must be >= 0 and strictly increasing [full steps/s]", rates)
    if any(t < 0.0 or t > holding for t in torques):
        f.fail(
            "pullout_torque_nm",
            f"each must lie between 0 and the holding torque ({holding:g} N m)",
            list(torques),
        )
    assumed = f.raw("assumed", [])
    if not isinstance(assumed, list) or not all(isinstance(a, str) for a in assumed):
        f.fail("assumed", "must be a list of field names", assumed)
    motor = StepperMotor(
        name=name,
        model=f.string("model"),
        step_angle_deg=step,
        holding_torque_nm=holding,
        rotor_inertia_kgm2=f.number("rotor_inertia_kgm2", positive=True),
        detent_torque_nm=f.number("detent_torque_nm", 0.0, minimum=0.0),
        rated_current_a=f.number("rated_current_a", positive=True),
        mass_kg=f.number("mass_kg", 0.0, minimum=0.0),
        supply_v=f.number("supply_v", positive=True),
        drive_current_a=f.number("drive_current_a", positive=True),
        pullout_rate_hz=tuple(rates),
        pullout_torque_nm=tuple(torques),
        source=f.string("source", ""),
        assumed=tuple(assumed),
    )
    unknown = sorted(set(assumed) - set(f.data))
    if unknown:
        f.fail("assumed", "names a field this table does not have", unknown[0])
    f.finish()
    return motor


def _link(f: Fields) -> LinkMass:
    link = LinkMass(
        mass_kg=f.number("mass_kg", positive=True),
        com_m=f.number("com_m", minimum=0.0),
        inertia_kgm2=f.number("inertia_kgm2", positive=True),
        source=f.string("source", ""),
        measured=f.boolean("measured", False),
    )
    f.finish()
    return link


def joint_drive(f: Fields, joint: str, motors: dict[str, StepperMotor]) -> JointDrive:
    """A joint's drive from its axis table (``[shoulder]``, ``[elbow]``): reads ``motor``,
    ``gear_ratio``, ``microsteps``, ``damping_nms``, ``coulomb_nm`` and ``max_step_rate_hz``,
    and leaves the table's other keys to the stepper configuration."""
    name = f.string("motor")
    if name not in motors:
        known = ", ".join(sorted(motors)) or "none"
        f.fail("motor", f"names no [motors] entry of this file (it has: {known})", name)
    drive = JointDrive(
        joint=joint,
        motor=motors[name],
        gear_ratio=f.number("gear_ratio", 1.0, positive=True),
        microsteps=f.integer("microsteps", 16, minimum=1),
        damping_nms=f.number("damping_nms", 0.0, minimum=0.0),
        coulomb_nm=f.number("coulomb_nm", 0.0, minimum=0.0),
        max_step_rate_hz=f.number("max_step_rate_hz", math.inf, positive=True),
    )
    full = f.integer("full_steps_per_rev", round(drive.motor.full_steps_per_rev), minimum=1)
    if full != round(drive.motor.full_steps_per_rev):
        f.fail(
            "full_steps_per_rev",
            f"disagrees with motor {name}'s step angle of {drive.motor.step_angle_deg:g} deg",
            full,
        )
    return drive


def parse_drive(top: Fields, axes: dict[str, Fields] | None = None) -> Drive:
    """The drive from a parsed hardware record.

    Reads ``safety_factor``, ``[motors]`` and ``[links]`` (and finishes those two tables), and
    the drive keys of ``[shoulder]`` and ``[elbow]`` (:func:`joint_drive`) through ``axes``,
    the views of those tables the stepper configuration reads the rest of (new ones when
    None; then nothing checks their other keys).
    """
    motors_f = top.table("motors")
    if not motors_f.data:
        motors_f.fail("", "needs at least one [motors.NAME] table")
    motors = {name: _motor(motors_f.table(name), name) for name in list(motors_f.data)}
    motors_f.finish()
    links_f = top.table("links")
    links = (_link(links_f.table(LINKS[0])), _link(links_f.table(LINKS[1])))
    links_f.finish()
    axes = axes or {j: top.table(j) for j in JOINTS}
    joints = (
        joint_drive(axes[JOINTS[0]], JOINTS[0], motors),
        joint_drive(axes[JOINTS[1]], JOINTS[1], motors),
    )
    factor = top.number("safety_factor", DEFAULT_SAFETY_FACTOR, minimum=1.0)
    return Drive(joints, links, factor, Path(top.file) if top.file is not None else None)


#: The hardware record's format that holds motors and link masses.
HARDWARE_FORMAT = 2


def load_drive(path: str | Path = DEFAULT_HARDWARE) -> Drive:
    """Read the drive part of a hardware record (the stepper configuration file).

    Raises:
        DriveFileError: naming the file, the field and the value of the first problem (a
            record of another format than :data:`HARDWARE_FORMAT` among them).
    """
    path = Path(path)
    _, data = read_toml_file(path, error=DriveFileError, what="a hardware record is a few kB")
    top = Fields(data, file=path, error=DriveFileError)
    version = top.integer("format")
    if version != HARDWARE_FORMAT:
        top.fail(
            "format",
            f"a hardware record with motors and link masses is format {HARDWARE_FORMAT} "
            f"(see {DEFAULT_HARDWARE})",
            version,
        )
    return parse_drive(top)

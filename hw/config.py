"""The stepper configuration (a TOML file, checked when read) and the one radians-to-steps
conversion of the project."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from harness.core.drive import HARDWARE_FORMAT, Drive, StepperMotor, joint_drive, parse_drive
from harness.core.fields import Fields, read_toml_file
from hw.errors import ConfigError

__all__ = [
    "DEFAULT_CONFIG",
    "FIRMWARE_MAX_STEP_RATE_HZ",
    "MAX_INTERVAL",
    "MIN_INTERVAL",
    "TICK_HZ",
    "TOLERANCE_TICKS",
    "AxisConfig",
    "HomingConfig",
    "StepperConfig",
    "homing_intervals",
    "load_config",
    "radians_to_steps",
    "step_limits",
]

DEFAULT_CONFIG = Path(__file__).resolve().parent / "steppers.toml"
AXES = ("shoulder", "elbow")
FIRMWARE_BAUD = 250000  # the firmware's UART is built for this rate only (P2R_BAUD)
TICK_HZ = 2_000_000  # the board's step timer (P2R_TICK_HZ): Timer1 at F_CPU / 8
MIN_INTERVAL = 80  # the shortest step interval the firmware keeps [ticks] (P2R_MIN_INTERVAL)
MAX_INTERVAL = 65535  # the longest one move's 16-bit interval holds [ticks]
TOLERANCE_TICKS = 8  # 4 us: the plan times each step within this of its planned time
#: The highest step rate [steps/s] the firmware can time for a plan, per axis. Planned step
#: times are rounded to whole ticks, which can bring two steps up to one tick closer, and a
#: move may end up to TOLERANCE_TICKS late; at this rate the next step is then still at
#: least MIN_INTERVAL ticks away, so every step can be timed. 80 ticks alone (25 kHz) would
#: leave the plan no room: near it, it falls apart into single-step moves, more than the
#: serial link can carry (see ``hw.plan.link_moves_per_s``).
FIRMWARE_MAX_STEP_RATE_HZ = TICK_HZ / (MIN_INTERVAL + TOLERANCE_TICKS + 1)
# Inputs the firmware can read an endstop on: D9-D12 and A0-A5 (Arduino numbers 14-19).
ENDSTOP_PINS = {f"D{n}": n for n in range(9, 13)} | {f"A{n}": 14 + n for n in range(6)}


@dataclass(frozen=True)
class HomingConfig:
    """One joint's endstop switch and how it is homed.

    Attributes:
        pin: the Arduino pin number of the switch input (D9 = 9, A0 = 14).
        pin_name: the pin as written in the file ("D9").
        normally_closed: the switch is closed (input low) until it trips; a broken wire then
            reads as tripped.
        direction: +1 or -1, the joint direction [sign of rad] in which the switch lies.
        fast_rad_s: speed of the first approach [rad/s].
        slow_rad_s: speed of the second, precise approach [rad/s].
        backoff_rad: how far the joint backs off the switch between the approaches [rad].
        offset_rad: the joint angle at which the switch trips [rad]; the position after homing.
        park_rad: where ``python -m hw.home`` leaves the joint, inside the limits [rad].
    """

    pin: int
    pin_name: str
    normally_closed: bool
    direction: int
    fast_rad_s: float
    slow_rad_s: float
    backoff_rad: float
    offset_rad: float
    park_rad: float

    def toward_dir_flag(self, axis: AxisConfig) -> int:
        """The firmware's DIR flag (1: negative steps) of a step towards the switch."""
        return 1 if self.direction * axis.steps_per_rad < 0 else 0


@dataclass(frozen=True)
class AxisConfig:
    """One joint's motor and limits.

    Attributes:
        name: "shoulder" or "elbow".
        full_steps_per_rev: full steps per motor revolution [steps].
        microsteps: micro-steps per full step set on the driver.
        gear_ratio: motor revolutions per joint revolution.
        invert: the motor turns the joint the other way.
        angle_limits_rad: (lower, upper) joint angle [rad].
        max_velocity_rad_s: joint speed limit [rad/s].
        max_acceleration_rad_s2: joint acceleration limit [rad/s^2].
        max_step_rate_hz: step pulse rate limit [steps/s].
        homing: the endstop and homing settings; None without a switch.
    """

    name: str
    full_steps_per_rev: int
    microsteps: int
    gear_ratio: float
    invert: bool
    angle_limits_rad: tuple[float, float]
    max_velocity_rad_s: float
    max_acceleration_rad_s2: float
    max_step_rate_hz: float
    homing: HomingConfig | None = None

    @property
    def steps_per_rad(self) -> float:
        """Signed micro-steps per joint radian [steps/rad]; negative when inverted."""
        per_rev = self.full_steps_per_rev * self.microsteps * self.gear_ratio
        return (-1.0 if self.invert else 1.0) * per_rev / (2.0 * math.pi)


@dataclass(frozen=True)
class StepperConfig:
    """Both axes, the serial link and the board's safety times.

    Attributes:
        axes: (shoulder, elbow).
        baud: serial baud rate [bit/s].
        source: the file it was read from.
        drive: the motors, the links' masses and the torque margin (None: not known, and
            no motion may run).
        watchdog_ms: the board stops both axes and disables the drivers when no frame came
            from the host for this long [ms].
        idle_disable_ms: the board disables the drivers after this long without motion [ms].
    """

    axes: tuple[AxisConfig, AxisConfig]
    baud: int
    source: Path | None = None
    watchdog_ms: int = 250
    idle_disable_ms: int = 2000
    drive: Drive | None = None

    def at_clock_speed(self, speed: float) -> StepperConfig:
        """This configuration for a simulated board whose clock runs ``speed`` times as fast
        as real time: the board's watchdog and idle times scaled by ``speed``, so that they
        give the host the wall-clock margins a real board gives."""
        if speed == 1.0:
            return self
        return replace(
            self,
            watchdog_ms=min(round(self.watchdog_ms * speed), 0xFFFF),
            idle_disable_ms=min(round(self.idle_disable_ms * speed), 0xFFFF),
        )


def radians_to_steps(
    axis: AxisConfig, angle_rad: NDArray[np.float64] | float
) -> NDArray[np.float64]:
    """Joint angle [rad] to motor position [micro-steps, not rounded], the only such conversion."""
    return np.asarray(angle_rad, dtype=float) * axis.steps_per_rad


def step_limits(axis: AxisConfig) -> tuple[int, int]:
    """The joint's angle limits as (lower, upper) motor positions [micro-steps].

    Rounded as the planner rounds positions, so every planned position lies inside.
    """
    a, b = (round(float(radians_to_steps(axis, q))) for q in axis.angle_limits_rad)
    return (min(a, b), max(a, b))


def homing_intervals(axis: AxisConfig) -> tuple[int, int, int]:
    """(fast, slow) step intervals [ticks] and the back-off [micro-steps] of an axis' homing."""
    h = axis.homing
    assert h is not None
    spr = abs(axis.steps_per_rad)
    return (
        round(TICK_HZ / (h.fast_rad_s * spr)),
        round(TICK_HZ / (h.slow_rad_s * spr)),
        max(round(h.backoff_rad * spr), 1),
    )


def _homing(f: Fields, spr: float, limits: tuple[float, float]) -> HomingConfig | None:
    if not f.has("endstop_pin"):
        for key in ("endstop_normally_closed", "home_direction", "home_offset_rad"):
            if f.has(key):
                f.fail(key, "needs endstop_pin (the switch input) in the same table", f.raw(key))
        return None
    name = f.string("endstop_pin")
    if name not in ENDSTOP_PINS:
        f.fail("endstop_pin", f"must be one of {', '.join(ENDSTOP_PINS)}", name)
    nc = f.boolean("endstop_normally_closed", True)
    direction = f.integer("home_direction")
    if direction not in (-1, 1):
        f.fail("home_direction", "must be -1 or 1 (the joint direction of the switch)", direction)
    speeds = []
    for key, default in (("home_fast_rad_s", 0.3), ("home_slow_rad_s", 0.03)):
        v = f.number(key, default, positive=True)
        interval = TICK_HZ / (v * abs(spr))
        if not MIN_INTERVAL <= interval <= MAX_INTERVAL:
            f.fail(
                key,
                f"gives a step interval outside the firmware's {MIN_INTERVAL} to "
                f"{MAX_INTERVAL} ticks",
                v,
            )
        speeds.append(v)
    backoff = f.number("home_backoff_rad", 0.05, positive=True)
    offset = f.number("home_offset_rad")
    park = f.number("park_rad")
    lo, hi = limits
    if not lo <= park <= hi:
        f.fail("park_rad", f"must lie inside angle_limits_rad [{lo:.4f}, {hi:.4f}]", park)
    return HomingConfig(
        ENDSTOP_PINS[name], name, nc, direction, speeds[0], speeds[1], backoff, offset, park
    )


def _axis(f: Fields, name: str, motors: dict[str, StepperMotor] | None = None) -> AxisConfig:
    if motors is not None:
        joint_drive(f, name, motors)  # reads (and checks) the drive keys of this table
    full = f.integer("full_steps_per_rev", 200, minimum=1)
    micro = f.integer("microsteps", 16, minimum=1)
    if micro & (micro - 1) or micro > 256:
        f.fail("microsteps", "must be a power of two up to 256, as drivers offer", micro)
    gear = f.number("gear_ratio", 1.0, positive=True)
    invert = f.boolean("invert", False)
    lo, hi = f.pair("angle_limits_rad")
    if lo >= hi:
        f.fail("angle_limits_rad", "lower limit must be below the upper limit [rad]", [lo, hi])
    vmax = f.number("max_velocity_rad_s", positive=True)
    amax = f.number("max_acceleration_rad_s2", positive=True)
    rate = f.number("max_step_rate_hz", positive=True)
    if rate > FIRMWARE_MAX_STEP_RATE_HZ:
        f.fail(
            "max_step_rate_hz",
            f"must be at most {FIRMWARE_MAX_STEP_RATE_HZ:.0f} steps/s, what the firmware can "
            f"time: its shortest interval is {MIN_INTERVAL} ticks of {1e6 / TICK_HZ:g} us, "
            f"and each planned step may be rounded by a tick and timed up to "
            f"{TOLERANCE_TICKS} ticks late",
            rate,
        )
    spr = (-1.0 if invert else 1.0) * full * micro * gear / (2.0 * math.pi)
    homing = _homing(f, spr, (lo, hi))
    f.finish()
    return AxisConfig(name, full, micro, gear, invert, (lo, hi), vmax, amax, rate, homing)


def load_config(path: str | Path = DEFAULT_CONFIG) -> StepperConfig:
    """Read and check a stepper configuration file.

    Raises:
        ConfigError: naming the file, the field and the value of the first problem.
    """
    path = Path(path)
    _, data = read_toml_file(path, error=ConfigError, what="a stepper configuration is a few kB")
    top = Fields(data, file=path, error=ConfigError)
    version = top.integer("format")
    if version == 1:
        top.fail(
            "format",
            "format 1 has no motors or link masses, which the torque check needs: add "
            "safety_factor, [motors.NAME], [links.link1], [links.link2] and each axis' motor "
            f"key as in {DEFAULT_CONFIG}, then set format = {HARDWARE_FORMAT}",
            version,
        )
    if version != HARDWARE_FORMAT:
        top.fail(
            "format", f"this planar2r reads stepper configuration format {HARDWARE_FORMAT}", version
        )
    baud = top.integer("baud", FIRMWARE_BAUD)
    if baud != FIRMWARE_BAUD:
        top.fail("baud", f"the firmware talks at {FIRMWARE_BAUD} baud only (P2R_BAUD)", baud)
    watchdog = top.integer("watchdog_ms", 250, minimum=20)
    if watchdog > 5000:
        top.fail("watchdog_ms", "must be at most 5000 ms: a lost host must stop the arm", watchdog)
    idle = top.integer("idle_disable_ms", 2000, minimum=0)
    if idle > 65535:
        top.fail("idle_disable_ms", "must be at most 65535 ms", idle)
    axes = {name: top.table(name) for name in AXES}
    drive = parse_drive(top, axes)
    motors = {j.motor.name: j.motor for j in drive.joints}
    shoulder = _axis(axes["shoulder"], "shoulder", motors)
    elbow = _axis(axes["elbow"], "elbow", motors)
    pins = [ax.homing.pin_name for ax in (shoulder, elbow) if ax.homing]
    if len(pins) == 2 and pins[0] == pins[1]:
        top.fail("elbow.endstop_pin", "the shoulder's switch uses that pin already", pins[1])
    top.finish()
    return StepperConfig((shoulder, elbow), baud, path, watchdog, idle, drive)

"""The stepper configuration (a TOML file, checked when read) and the one radians-to-steps
conversion of the project."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from harness.fields import Fields
from hw.errors import ConfigError

__all__ = ["DEFAULT_CONFIG", "AxisConfig", "StepperConfig", "load_config", "radians_to_steps"]

DEFAULT_CONFIG = Path(__file__).resolve().parent / "steppers.toml"
AXES = ("shoulder", "elbow")
BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 250000, 500000, 1000000)
BOARD_MAX_STEP_RATE_HZ = 25000.0  # the firmware's shortest interval: 80 ticks of 0.5 us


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

    @property
    def steps_per_rad(self) -> float:
        """Signed micro-steps per joint radian [steps/rad]; negative when inverted."""
        per_rev = self.full_steps_per_rev * self.microsteps * self.gear_ratio
        return (-1.0 if self.invert else 1.0) * per_rev / (2.0 * math.pi)


@dataclass(frozen=True)
class StepperConfig:
    """Both axes and the serial link.

    Attributes:
        axes: (shoulder, elbow).
        baud: serial baud rate [bit/s].
        source: the file it was read from.
    """

    axes: tuple[AxisConfig, AxisConfig]
    baud: int
    source: Path | None = None


def radians_to_steps(
    axis: AxisConfig, angle_rad: NDArray[np.float64] | float
) -> NDArray[np.float64]:
    """Joint angle [rad] to motor position [micro-steps, not rounded], the only such conversion."""
    return np.asarray(angle_rad, dtype=float) * axis.steps_per_rad


def _axis(f: Fields, name: str) -> AxisConfig:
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
    if rate > BOARD_MAX_STEP_RATE_HZ:
        f.fail(
            "max_step_rate_hz",
            f"the firmware steps at most {BOARD_MAX_STEP_RATE_HZ:g} Hz per axis",
            rate,
        )
    f.finish()
    return AxisConfig(name, full, micro, gear, invert, (lo, hi), vmax, amax, rate)


def load_config(path: str | Path = DEFAULT_CONFIG) -> StepperConfig:
    """Read and check a stepper configuration file.

    Raises:
        ConfigError: naming the file, the field and the value of the first problem.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ConfigError(path, "", f"cannot read the file: {e.strerror}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(path, "", f"not valid TOML: {e}") from None
    top = Fields(data, file=path, error=ConfigError)
    if top.integer("format") != 1:
        top.fail("format", "this planar2r reads stepper configuration format 1", data["format"])
    baud = top.integer("baud", 250000)
    if baud not in BAUD_RATES:
        top.fail("baud", f"must be one of {', '.join(map(str, BAUD_RATES))}", baud)
    shoulder = _axis(top.table("shoulder"), "shoulder")
    elbow = _axis(top.table("elbow"), "elbow")
    top.finish()
    return StepperConfig((shoulder, elbow), baud, path)

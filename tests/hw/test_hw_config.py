"""Stepper configuration: defaults, the radians-to-steps conversion, bad files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hw.config import DEFAULT_CONFIG, load_config, radians_to_steps
from hw.errors import ConfigError


def test_defaults_are_200_full_steps_and_16_microsteps() -> None:
    config = load_config()
    shoulder, elbow = config.axes
    assert (shoulder.full_steps_per_rev, shoulder.microsteps) == (200, 16)
    assert radians_to_steps(shoulder, 2 * math.pi) == pytest.approx(3200.0)
    assert config.baud == 250000
    assert elbow.name == "elbow"


def test_gear_ratio_and_inversion_scale_and_flip_the_steps(tmp_path: Path) -> None:
    text = DEFAULT_CONFIG.read_text().replace("gear_ratio = 1.0", "gear_ratio = 3.0", 1)
    text = text.replace("invert = false", "invert = true", 1)
    path = tmp_path / "c.toml"
    path.write_text(text)
    shoulder = load_config(path).axes[0]
    np.testing.assert_allclose(radians_to_steps(shoulder, np.array([math.pi])), [-4800.0])


@pytest.mark.parametrize(
    ("old", "new", "field", "fragment"),
    [
        ("microsteps = 16", "microsteps = 12", "shoulder.microsteps", "power of two"),
        ("gear_ratio = 1.0", "gear_ratio = nan", "shoulder.gear_ratio", "finite"),
        ("gear_ratio = 1.0", "gear_ratio = -2.0", "shoulder.gear_ratio", "positive"),
        ("baud = 250000", "baud = 12345", "baud", "250000 baud only"),
        ("baud = 250000", "baud = 115200", "baud", "250000 baud only"),
        ('endstop_pin = "D9"', 'endstop_pin = "D3"', "shoulder.endstop_pin", "must be one of"),
        ('endstop_pin = "D10"', 'endstop_pin = "D9"', "elbow.endstop_pin", "uses that pin"),
        ("home_direction = -1", "home_direction = 0", "shoulder.home_direction", "-1 or 1"),
        ("park_rad = 0.0", "park_rad = -1.0", "shoulder.park_rad", "inside angle_limits"),
        ("watchdog_ms = 250", "watchdog_ms = 60000", "watchdog_ms", "at most 5000"),
        (
            "home_slow_rad_s = 0.1",
            "home_slow_rad_s = 0.001",
            "shoulder.home_slow_rad_s",
            "80 to 65535 ticks",
        ),
        ("invert = false", "invert = 'no'", "shoulder.invert", "true or false"),
        ("format = 2", "format = 1", "format", "format 1 has no motors or link masses"),
        ('motor = "nema17"', 'motor = "nema8"', "elbow.motor", "names no [motors] entry"),
        ("damping_nms = 0.05", "damping_nms = -1.0", "shoulder.damping_nms", "at least 0"),
        ("[links.link2]", "[links.link3]", "links.link2", "missing"),
        (
            "max_step_rate_hz = 20000.0",
            "max_step_rate_hz = 90000.0",
            "shoulder.max_step_rate_hz",
            "at most 22472 steps/s",
        ),
        (
            "full_steps_per_rev = 200",
            "full_steps_per_rev = 200\nteeth = 3",
            "shoulder.teeth",
            "unknown key",
        ),
        ("max_velocity_rad_s = 1.5\n", "\n", "shoulder.max_velocity_rad_s", "missing"),
        ("[elbow]", "[elbow", "", "not valid TOML"),
    ],
)
def test_bad_configuration_names_file_field_and_value(tmp_path, old, new, field, fragment) -> None:
    text = DEFAULT_CONFIG.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert err.value.field == field
    assert fragment in str(err.value)
    assert str(path) in str(err.value)


def test_a_25_khz_step_rate_is_refused_naming_file_field_value_and_why(tmp_path) -> None:
    """25 kHz is the firmware's 80-tick interval itself: no room left to time a plan."""
    text = DEFAULT_CONFIG.read_text()
    old = "max_velocity_rad_s = 2.0\nmax_acceleration_rad_s2 = 6.0\nmax_step_rate_hz = 20000.0"
    assert old in text
    path = tmp_path / "fast.toml"
    path.write_text(text.replace(old, old.replace("20000.0", "25000.0")))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert err.value.field == "elbow.max_step_rate_hz" and err.value.value == 25000.0
    message = str(err.value)
    assert message.startswith(f"{path}: elbow.max_step_rate_hz: must be at most 22472 steps/s")
    assert "80 ticks of 0.5 us" in message and "(got 25000.0)" in message


def test_the_step_rate_cap_leaves_the_tolerance_and_a_tick_above_the_shortest_interval(
    tmp_path,
) -> None:
    from hw.config import FIRMWARE_MAX_STEP_RATE_HZ, MIN_INTERVAL, TICK_HZ, TOLERANCE_TICKS

    assert TICK_HZ / FIRMWARE_MAX_STEP_RATE_HZ == MIN_INTERVAL + TOLERANCE_TICKS + 1  # 89
    for rate, ok in ((22_471.0, True), (22_473.0, False)):
        path = tmp_path / f"{rate:.0f}.toml"
        path.write_text(
            DEFAULT_CONFIG.read_text().replace(
                "max_step_rate_hz = 20000.0", f"max_step_rate_hz = {rate}", 1
            )
        )
        if ok:
            assert load_config(path).axes[0].max_step_rate_hz == rate
        else:
            with pytest.raises(ConfigError, match=r"shoulder\.max_step_rate_hz"):
                load_config(path)

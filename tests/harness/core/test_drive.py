"""The hardware record: motors with pull-out curves, drives and link masses, checked when read."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from harness.core.drive import DEFAULT_HARDWARE, DriveFileError, JointDrive, load_drive

TEXT = DEFAULT_HARDWARE.read_text()


def edited(tmp_path: Path, old: str, new: str) -> Path:
    assert old in TEXT, old
    path = tmp_path / "hw.toml"
    path.write_text(TEXT.replace(old, new, 1))
    return path


def pullout_by_hand(rates: list[float], torques: list[float], hold: float, x: float) -> float:
    """Piecewise-linear through (0, hold) and the points; 0 beyond the last: a plain loop."""
    xs, ys = [0.0, *rates], [hold, *torques]
    if x > xs[-1]:
        return 0.0
    for k in range(len(xs) - 1):
        if xs[k] <= x <= xs[k + 1]:
            w = (x - xs[k]) / (xs[k + 1] - xs[k])
            return ys[k] + w * (ys[k + 1] - ys[k])
    raise AssertionError(x)


def test_the_shipped_record_has_a_nema23_shoulder_and_a_nema17_elbow_with_sources() -> None:
    drive = load_drive()
    shoulder, elbow = drive.joints
    assert "23HS22" in shoulder.motor.model and "17HS19" in elbow.motor.model
    assert shoulder.holding_torque_nm > elbow.holding_torque_nm
    for j in drive.joints:
        assert j.motor.source and "pullout_torque_nm" in j.motor.assumed
        assert j.motor.rotor_teeth == 50.0
    assert drive.safety_factor == 1.5
    assert all(link.source.startswith("assumed") and not link.measured for link in drive.links)


def test_pull_out_torque_is_the_datasheet_curve_interpolated_and_none_beyond_it() -> None:
    motor = load_drive().joints[0].motor
    rates = np.linspace(0.0, 1.2 * motor.pullout_rate_hz[-1], 997)
    expected = [
        pullout_by_hand(
            list(motor.pullout_rate_hz), list(motor.pullout_torque_nm), motor.holding_torque_nm, r
        )
        for r in rates
    ]
    np.testing.assert_allclose(motor.pullout_at(rates), expected, rtol=0, atol=1e-12)
    assert motor.pullout_at(-250.0) == motor.pullout_at(250.0)  # either direction


def test_a_gear_multiplies_the_torque_and_the_step_rate_and_the_reflected_inertia() -> None:
    direct = load_drive().joints[1]
    geared = dataclasses.replace(direct, gear_ratio=4.0)
    w = np.array([0.0, 0.5, 2.0, 5.0])
    np.testing.assert_allclose(geared.full_step_rate_hz(w), 4.0 * direct.full_step_rate_hz(w))
    np.testing.assert_allclose(
        geared.available_torque_nm(w), 4.0 * direct.motor.pullout_at(4.0 * w * 200 / (2 * math.pi))
    )
    assert geared.reflected_inertia_kgm2 == pytest.approx(16.0 * direct.motor.rotor_inertia_kgm2)
    assert isinstance(geared, JointDrive)


def test_the_links_masses_and_the_joints_friction_make_the_arms_dynamics() -> None:
    drive = load_drive()
    dyn = drive.dynamics(0.3)
    assert (dyn.m1_kg, dyn.c1_m, dyn.i1_kgm2) == (0.5, 0.27, 0.0026)
    assert dyn.armature_kgm2 == (3.0e-5, 8.2e-6)
    assert dyn.damping_nms == (0.05, 0.05)


@pytest.mark.parametrize(
    ("old", "new", "field", "message"),
    [
        ('motor = "nema23"', 'motor = "nema99"', "shoulder.motor", "names no [motors] entry"),
        (
            "pullout_rate_hz = [100.0, 500.0,",
            "pullout_rate_hz = [500.0, 100.0,",
            "motors.nema23.pullout_rate_hz",
            "strictly increasing",
        ),
        (
            "pullout_torque_nm = [1.10,",
            "pullout_torque_nm = [1.30,",
            "motors.nema23.pullout_torque_nm",
            "between 0 and the holding torque",
        ),
        ("mass_kg = 0.5\n", "mass_kg = -0.5\n", "links.link1.mass_kg", "must be"),
        ("safety_factor = 1.5", "safety_factor = 0.8", "safety_factor", "at least 1"),
        (
            'assumed = ["detent_torque_nm",',
            'assumed = ["colour",',
            "motors.nema23.assumed",
            "names a field",
        ),
        ("step_angle_deg = 1.8", "step_angle_deg = 1.7", "motors.nema23.step_angle_deg", "4 full"),
        ("format = 2", "format = 1", "format", "format 2"),
    ],
)
def test_a_bad_record_names_the_file_the_field_and_the_value(
    tmp_path, old, new, field, message
) -> None:
    path = edited(tmp_path, old, new)
    with pytest.raises(DriveFileError) as info:
        load_drive(path)
    text = str(info.value)
    assert text.startswith(f"{path}: {field}:") and message in text

"""The MuJoCo model takes the links' masses, the rotor inertias, the friction and the servos'
limits from the hardware record: one source for MuJoCo and the torque check."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from harness.core.drive import load_drive
from harness.sim.model import MODELS, arm_dynamics, build_model


def test_the_model_file_holds_the_shipped_records_numbers_for_a_standalone_load(case1) -> None:
    plain = mujoco.MjModel.from_xml_path(str(MODELS / "scene.xml"))
    built = build_model(case1).model
    assert arm_dynamics(plain) == pytest.approx(arm_dynamics(built))
    for field in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange"):
        np.testing.assert_allclose(getattr(plain, field)[:2], getattr(built, field)[:2], rtol=1e-9)


def test_measured_masses_in_the_record_reach_the_model(case1) -> None:
    drive = load_drive()
    heavier = dataclasses.replace(
        drive,
        links=(
            dataclasses.replace(drive.links[0], mass_kg=0.9, com_m=0.22, inertia_kgm2=0.006),
            drive.links[1],
        ),
        joints=(dataclasses.replace(drive.joints[0], gear_ratio=3.0), drive.joints[1]),
    )
    model = build_model(case1, drive=heavier).model
    assert arm_dynamics(model) == heavier.dynamics(0.3)
    shoulder = heavier.joints[0]
    assert model.actuator_forcerange[0, 1] == pytest.approx(3.0 * 1.26)
    assert model.actuator_gainprm[0, 0] == pytest.approx(50 * 3.0 * shoulder.holding_torque_nm)
    assert model.dof_armature[0] == pytest.approx(9.0 * shoulder.motor.rotor_inertia_kgm2)


def test_a_scenarios_own_hardware_record_is_the_one_the_model_uses(edited_case, tmp_path) -> None:
    from harness.core.drive import DEFAULT_HARDWARE
    from harness.core.scenario_file import load_scenario

    record = tmp_path / "my_arm.toml"
    record.write_text(DEFAULT_HARDWARE.read_text().replace("mass_kg = 0.2\n", "mass_kg = 0.5\n"))
    scenario = load_scenario(
        edited_case(('time_law = "constant"\n', f'time_law = "torque"\nhardware = "{record}"\n'))
    )
    assert scenario.time_law == "torque"
    assert build_model(scenario).model.body("link2").mass[0] == pytest.approx(0.5)

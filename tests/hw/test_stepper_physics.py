"""The stepper physics (hw.twin.stepper) without the AVR simulator: driven from the plan's step
times or from a trajectory's samples quantised to micro-steps, checked against an independent
ODE integration, a static load, and the torque check."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from harness.bench.run import plan_scenario
from harness.core.scenario_file import load_scenario
from harness.core.timelaw import time_parameterise
from harness.core.torque import torque_check
from harness.sim.model import build_model
from hw.config import load_config
from hw.plan import plan_steps
from hw.twin.stepper import (
    commanded_from_plan,
    pullout_function,
    quantised_command,
    stepper_physics,
    stepper_replay,
)
from tests.conftest import SCENARIOS

CONFIG = load_config()
DRIVE = CONFIG.drive
assert DRIVE is not None
N = np.array([jd.motor.rotor_teeth * jd.gear_ratio for jd in DRIVE.joints])
FULL = np.array([jd.full_step_rad for jd in DRIVE.joints])


@pytest.fixture(scope="module")
def case1():
    """The case-1 Bezier run, planned here (not read from results/), and its model."""
    scenario = load_scenario(SCENARIOS / "case1.toml")
    run = plan_scenario(scenario, "bezier")
    return scenario, run, build_model(scenario)


def test_the_plans_step_times_lose_no_step_and_keep_small_load_angles(case1) -> None:
    _, run, model = case1
    trajectory = run.trajectory
    plan = plan_steps(CONFIG, trajectory.time_s, trajectory.q_rad)
    time_s, q_rad = commanded_from_plan(plan)
    # The command ends where the plan ends, in whole micro-steps.
    per_rad = np.array([ax.steps_per_rad for ax in CONFIG.axes])
    np.testing.assert_array_equal(np.rint(q_rad[-1] * per_rad), [ax.end_steps for ax in plan.axes])
    report = stepper_replay(model, DRIVE, time_s, q_rad)
    assert report.lost_steps == (0, 0) and not report.lost_any
    assert max(report.max_load_angle_deg) < 30.0  # a third of the stable region at most
    assert all(0.0 < e < FULL[0] for e in report.max_tracking_error_rad)
    assert report.duration_s == pytest.approx(time_s[-1] + 0.3, abs=1e-3)
    # The rotors settle: at the end each sits within a micro-step of its command.
    assert np.all(np.abs(report.q_cmd_rad[-1] - report.q_rad[-1]) < FULL / 16)
    assert "no step lost" in report.summary()
    # The trajectory's samples quantised to micro-steps say the same.
    sampled = stepper_physics(
        model,
        DRIVE,
        quantised_command(DRIVE, trajectory.time_s, trajectory.q_rad),
        trajectory.duration_s,
    )
    assert not sampled.lost_any
    np.testing.assert_allclose(sampled.max_load_angle_deg, report.max_load_angle_deg, atol=3.0)


def _too_fast(scenario, run):
    arm = dataclasses.replace(scenario.arm, max_acceleration=(80.0, 400.0), max_velocity=(8, 15))
    return time_parameterise(arm, run.plan.check.q, run.plan.path.xy)


def test_a_trajectory_far_beyond_the_motors_loses_steps_and_fails_the_torque_check(case1) -> None:
    scenario, run, model = case1
    time_s, q_rad = _too_fast(scenario, run)
    # Within the firmware's step-rate limit (20,000 micro-steps/s = 39 rad/s) ...
    speed = np.abs(np.diff(q_rad, axis=0) / np.diff(time_s)[:, None]).max(axis=0)
    assert np.all(speed < np.array([jd.step_rate_speed_rad_s for jd in DRIVE.joints]))
    # ... but far beyond the pull-out torque: the check refuses it ...
    torque = torque_check(DRIVE, scenario.arm, time_s, q_rad)
    assert not torque.ok and torque.margin < 1.0
    # ... and the physics loses steps on both joints, the rotors leaving their stable region.
    report = stepper_physics(model, DRIVE, quantised_command(DRIVE, time_s, q_rad), time_s[-1])
    assert report.lost_any and all(report.left_stable_region)
    assert all(abs(s) >= 4 for s in report.lost_steps)  # one electrical cycle is 4 full steps
    assert min(report.max_load_angle_deg) > 180.0
    assert "STEPS LOST" in report.summary()


def test_the_physics_and_the_torque_check_agree_over_time_scalings_of_one_path(case1) -> None:
    scenario, run, model = case1
    trajectory = run.trajectory
    verdicts = []
    # 2.4 and 2.45 times as fast lie just above the safety factor 1.5: the sharpest test.
    for scale in (0.2, 0.25, 0.3, 0.4, 1 / 2.45, 1 / 2.4, 0.6, 1.0):
        time_s = trajectory.time_s * scale
        torque = torque_check(DRIVE, scenario.arm, time_s, trajectory.q_rad)
        report = stepper_physics(
            model, DRIVE, quantised_command(DRIVE, time_s, trajectory.q_rad), time_s[-1]
        )
        verdicts.append((scale, torque.ok, report.lost_any))
        if torque.ok:
            assert not report.lost_any, (scale, torque.margin, report.summary())
        if report.lost_any:
            assert not torque.ok, (scale, torque.margin, report.summary())
    # The family spans both sides: some scalings pass, and some lose steps.
    assert any(ok for _, ok, _ in verdicts)
    assert any(lost for _, _, lost in verdicts)


def _oracle(model, command, t_end: float, drive) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """The same physics by hand: the 2R arm's equations of motion (the planar formulas of
    harness.core.dynamics, written out here) under the stepper torques, integrated by
    scipy's RK45 to a tight tolerance."""
    (a, b), (s, e) = drive.links, drive.joints
    teeth = np.array([jd.motor.rotor_teeth * jd.gear_ratio for jd in drive.joints])
    full = np.array([jd.full_step_rad for jd in drive.joints])
    l1 = model.model.body("link2").pos[0]
    m1, m2, c1, c2, i1, i2 = a.mass_kg, b.mass_kg, a.com_m, b.com_m, a.inertia_kgm2, b.inertia_kgm2
    arm = np.array([s.reflected_inertia_kgm2, e.reflected_inertia_kgm2])
    damp = np.array([s.damping_nms, e.damping_nms])
    gains = [jd.gear_ratio for jd in drive.joints]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:2], y[2:]
        cos2, h = math.cos(q[1]), m2 * l1 * c2 * math.sin(q[1])
        m11 = i1 + m1 * c1**2 + i2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cos2) + arm[0]
        m12 = i2 + m2 * (c2**2 + l1 * c2 * cos2)
        m22 = i2 + m2 * c2**2 + arm[1]
        qc = command(np.array([t]))[0]
        rate = np.abs(qd) / full  # the motors' full-step rates
        motors = [jd.motor for jd in drive.joints]
        pull = np.array([gains[j] * float(motors[j].pullout_at(rate[j])) for j in (0, 1)])
        tau = pull * np.sin(teeth * (qc - q)) - damp * qd
        bias = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
        qdd = np.linalg.solve(np.array([[m11, m12], [m12, m22]]), tau - bias)
        return np.concatenate([qd, qdd])

    q0 = command(np.array([0.0]))[0]
    t_eval = np.linspace(0.0, t_end, 401)
    sol = solve_ivp(rhs, (0.0, t_end), [*q0, 0.0, 0.0], t_eval=t_eval, rtol=1e-9, atol=1e-11)
    return sol.t, sol.y[:2].T


def _geared(drive, ratios: tuple[float, float]):  # type: ignore[no-untyped-def]
    """The drive with gearboxes of these ratios (motor turns per joint turn)."""
    joints = tuple(
        dataclasses.replace(jd, gear_ratio=g) for jd, g in zip(drive.joints, ratios, strict=True)
    )
    return dataclasses.replace(drive, joints=joints)


@pytest.mark.parametrize("ratios", [(1.0, 1.0), (3.0, 2.0)], ids=["direct", "geared"])
def test_the_physics_agrees_with_an_independent_ode_integration(case1, ratios) -> None:
    _, _, model = case1
    drive = _geared(DRIVE, ratios)
    n = np.array([jd.motor.rotor_teeth * jd.gear_ratio for jd in drive.joints])
    q0 = np.array([1.2, -0.8])
    # rad/s: 318 and 477 full steps/s direct (on the pull-out curve), more through gears.
    speed = np.array([1.0, -1.5]) / np.array(ratios) ** 0.5

    def command(t: np.ndarray) -> np.ndarray:
        return q0 + np.minimum(np.asarray(t), 0.4)[:, None] * speed  # constant speed, then hold

    t_end = 0.6
    t_ref, q_ref = _oracle(model, command, t_end, drive)
    report = stepper_physics(model, drive, command, 0.4, settle_s=0.2, timestep_s=0.1e-3)
    q_sim = np.column_stack([np.interp(t_ref, report.time_s, report.q_rad[:, j]) for j in (0, 1)])
    load_ref = np.degrees(np.abs(n * (command(t_ref) - q_ref))).max(axis=0)
    # The ramp's start jerks the rotors to a load angle of tens of degrees ...
    assert np.all(load_ref > 10.0)
    np.testing.assert_allclose(report.max_load_angle_deg, load_ref, rtol=0.03)
    # ... and the joint angles agree within 1 electrical degree throughout.
    assert np.all(np.degrees(np.abs(n * (q_sim[1:] - q_ref[1:]))) < 1.0)
    # The default time step stays within a few electrical degrees of it too.
    coarse = stepper_physics(model, drive, command, 0.4, settle_s=0.2)
    np.testing.assert_allclose(coarse.max_load_angle_deg, load_ref, rtol=0.1)


#: The pose the static-load tests hold [rad].
HELD = np.array([1.0, 0.5])


def _held_under_elbow_load(model, load_nm: float, *, settle_s: float):  # type: ignore[no-untyped-def]
    """Both rotors commanded to stay at :data:`HELD` while a constant torque loads the elbow."""
    return stepper_physics(
        model,
        DRIVE,
        lambda t: np.tile(HELD, (np.size(t), 1)),
        0.0,
        settle_s=settle_s,
        external_nm=(0.0, load_nm),
    )


@pytest.mark.parametrize("fraction", [0.3, 0.6])
def test_a_static_load_below_holding_torque_gives_the_sine_laws_load_angle(
    case1, fraction: float
) -> None:
    _, _, model = case1
    hold = DRIVE.joints[1].holding_torque_nm
    # The shoulder, swung by the elbow's reaction, settles slowly.
    report = _held_under_elbow_load(model, fraction * hold, settle_s=10.0)
    # G T sin(N (q_cmd - q)) + tau = 0 at rest: the rotor leads by asin(tau / T) / N.
    lead = report.q_rad[-1, 1] - HELD[1]
    assert lead == pytest.approx(math.asin(fraction) / N[1], rel=0.01)
    assert report.q_rad[-1, 0] == pytest.approx(HELD[0], abs=FULL[0] / 100)
    assert not report.lost_any


def test_a_static_load_above_holding_torque_slips(case1) -> None:
    _, _, model = case1
    hold = DRIVE.joints[1].holding_torque_nm
    report = _held_under_elbow_load(model, 1.2 * hold, settle_s=0.2)
    assert report.left_stable_region[1]  # the elbow spins off (and swings the shoulder)
    assert report.lost_any and report.lost_steps[1] != 0
    assert report.max_load_angle_deg[1] > 360.0


def test_the_loops_pullout_curve_is_the_drives() -> None:
    for jd in DRIVE.joints:
        curve = pullout_function(jd)
        speeds = np.linspace(0.0, 1.2 * jd.top_speed_rad_s, 997)
        np.testing.assert_allclose(
            [curve(w) for w in speeds], jd.available_torque_nm(speeds), rtol=1e-12, atol=1e-15
        )
        assert curve(-speeds[100]) == curve(speeds[100])

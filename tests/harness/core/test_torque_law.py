"""The torque-limited time law: its output keeps the torque check and the speed limits, it uses
what a light arm allows and slows a heavy one, its limit line lies below the exact limit with
the error it reports, and the constant law does not change with it.

The oracles share none of the law's passes: the torque check of the output grid
(:func:`harness.core.torque.torque_check`, itself checked against the 2R formulas written out),
finite differences of the output, and brute force over a fine grid of joint speeds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from harness.bench.run import plan_scenario
from harness.core.drive import Drive, JointDrive, StepperMotor
from harness.core.scenario import Scenario
from harness.core.timelaw import time_parameterise, trajectory_from_path
from harness.core.torque import torque_check
from harness.core.torque_law import (
    TORQUE_LAW,
    TorqueFit,
    fit_torque_limit,
    speed_limits_rad_s,
    time_parameterise_torque,
    torque_limit_nm,
    zero_torque_speed_rad_s,
)

CASES = ("case1", "case2")
PLANNERS = ("bezier", "nurbs")


@pytest.fixture(scope="module")
def paths(case1: Scenario, case2: Scenario) -> dict[str, tuple[Scenario, np.ndarray, np.ndarray]]:
    """``CASE_PLANNER`` to (scenario, checked joint path, tip path) of each paper path."""
    out = {}
    for scenario in (case1, case2):
        for planner in PLANNERS:
            run = plan_scenario(scenario, planner)
            out[f"{scenario.name}_{planner}"] = (scenario, run.plan.check.q, run.plan.path.xy)
    return out


def heavier(drive: Drive, factor: float) -> Drive:
    """The drive with both links' masses and inertias scaled by ``factor``."""
    links = tuple(
        dataclasses.replace(
            link, mass_kg=link.mass_kg * factor, inertia_kgm2=link.inertia_kgm2 * factor
        )
        for link in drive.links
    )
    return dataclasses.replace(drive, links=links)


# --- the output ------------------------------------------------------------------------


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("planner", PLANNERS)
def test_output_keeps_the_safety_factor_and_the_speed_limits(
    paths, case: str, planner: str
) -> None:
    scenario, q, xy = paths[f"{case}_{planner}"]
    drive = scenario.drive
    timed = time_parameterise_torque(scenario.arm, drive, q, xy)
    t, q_t = timed.time_s, timed.q_rad

    report = torque_check(drive, scenario.arm, t, q_t)
    assert report.safety_factor == drive.safety_factor
    assert report.ok, report.summary()
    assert timed.margin == pytest.approx(report.margin)

    speed = np.abs(np.diff(q_t, axis=0)) / np.diff(t)[:, None]
    limits = speed_limits_rad_s(scenario.arm, drive)
    assert np.all(speed.max(axis=0) <= limits), f"peak speeds {speed.max(axis=0)} over {limits}"
    # From rest at the path's start to rest at its end, on a uniform grid.
    np.testing.assert_array_equal(q_t[[0, -1]], q[[0, -1]])
    np.testing.assert_allclose(np.diff(t), t[1] - t[0], rtol=1e-9)
    assert t[1] - t[0] <= 0.01 + 1e-12


def test_a_light_arm_moves_faster_than_under_the_constant_limits(case1: Scenario) -> None:
    constant = plan_scenario(case1, "bezier").trajectory
    torque = plan_scenario(dataclasses.replace(case1, time_law="torque"), "bezier").trajectory
    assert torque.meta["time_law"] == TORQUE_LAW
    assert constant.meta["time_law"] != TORQUE_LAW
    assert torque.duration_s < constant.duration_s, (
        f"torque law {torque.duration_s:.3f} s, constant law {constant.duration_s:.3f} s"
    )


@pytest.mark.parametrize("factor", [20.0, 1000.0])
def test_a_heavier_arm_is_slower_and_still_keeps_the_safety_factor(paths, factor: float) -> None:
    scenario, q, xy = paths["case1_bezier"]
    light = time_parameterise_torque(scenario.arm, scenario.drive, q, xy)
    drive = heavier(scenario.drive, factor)
    heavy = time_parameterise_torque(scenario.arm, drive, q, xy)
    assert heavy.time_s[-1] > light.time_s[-1]
    assert torque_check(drive, scenario.arm, heavy.time_s, heavy.q_rad).ok
    # Without gravity, inertia alone can only slow the motion: at most as sqrt(factor) when
    # every torque is inertial (the motors' rotors are not scaled, so less than that).
    assert heavy.time_s[-1] <= light.time_s[-1] * math.sqrt(factor) * 1.02


def test_a_joint_whose_friction_the_motor_cannot_beat_is_refused(paths) -> None:
    scenario, q, xy = paths["case1_bezier"]
    shoulder = scenario.drive.joints[0]
    # More dry friction than the pull-out torque at rest over the safety factor.
    stuck = shoulder.motor.holding_torque_nm * shoulder.gear_ratio / scenario.drive.safety_factor
    drive = dataclasses.replace(
        scenario.drive,
        joints=(dataclasses.replace(shoulder, coulomb_nm=1.01 * stuck), scenario.drive.joints[1]),
    )
    with pytest.raises(ValueError, match=r"shoulder.*cannot move"):
        time_parameterise_torque(scenario.arm, drive, q, xy)


def test_a_joint_whose_friction_takes_all_its_torque_above_some_speed_moves_below_it(
    paths,
) -> None:
    scenario, q, xy = paths["case1_bezier"]
    shoulder = scenario.drive.joints[0]
    sf = scenario.drive.safety_factor
    # Viscous friction that, at 0.6 rad/s, equals the pull-out torque there over the safety
    # factor: within the scenario's 1.0 rad/s the limit crosses zero.
    w0 = 0.6
    damping = float(torque_limit_nm(shoulder, sf, w0) + shoulder.damping_nms * w0) / w0
    drive = dataclasses.replace(
        scenario.drive,
        joints=(dataclasses.replace(shoulder, damping_nms=damping), scenario.drive.joints[1]),
    )
    # The zero, found here on a fine grid of the exact limit.
    grid = np.linspace(0.0, 1.0, 200_001)
    zero = grid[np.argmax(torque_limit_nm(drive.joints[0], sf, grid) <= 0.0)]
    assert zero_torque_speed_rad_s(drive.joints[0], sf) == pytest.approx(zero, abs=1e-5)
    assert speed_limits_rad_s(scenario.arm, drive)[0] < zero
    timed = time_parameterise_torque(scenario.arm, drive, q, xy)
    assert torque_check(drive, scenario.arm, timed.time_s, timed.q_rad).ok
    speed = np.abs(np.diff(timed.q_rad[:, 0])) / np.diff(timed.time_s)
    assert speed.max() < zero


# --- the limit line --------------------------------------------------------------------


def made_up_joint() -> JointDrive:
    """A joint with a hand-made pull-out curve, a gearbox, and both kinds of friction."""
    motor = StepperMotor(
        name="made_up",
        model="a curve with a knee and a steep fall",
        step_angle_deg=1.8,
        holding_torque_nm=1.0,
        rotor_inertia_kgm2=1e-5,
        detent_torque_nm=0.0,
        rated_current_a=1.0,
        mass_kg=0.3,
        supply_v=24.0,
        drive_current_a=1.0,
        pullout_rate_hz=(200.0, 800.0, 1500.0, 2500.0),
        pullout_torque_nm=(0.95, 0.85, 0.40, 0.10),
    )
    return JointDrive(joint="elbow", motor=motor, gear_ratio=2.0, damping_nms=0.03, coulomb_nm=0.02)


def limit_by_hand(jd: JointDrive, safety_factor: float, w: np.ndarray) -> np.ndarray:
    """The exact limit, from the datasheet points written out: pull-out over the safety factor,
    less the joint's friction at that speed."""
    rate = w * jd.gear_ratio * jd.motor.full_steps_per_rev / (2.0 * math.pi)
    xs = [0.0, *jd.motor.pullout_rate_hz]
    ys = [jd.motor.holding_torque_nm, *jd.motor.pullout_torque_nm]
    pullout = jd.gear_ratio * np.interp(rate, xs, ys)
    return pullout / safety_factor - jd.damping_nms * w - jd.coulomb_nm


def speed_grid(jd: JointDrive, w_top: float, n: int = 100_001) -> np.ndarray:
    """A fine grid over [0, w_top] with the curve's points (as joint speeds) on it."""
    knots = np.asarray(jd.motor.pullout_rate_hz) * 2.0 * math.pi
    knots /= jd.motor.full_steps_per_rev * jd.gear_ratio
    return np.union1d(np.linspace(0.0, w_top, n), knots[knots < w_top])


def fit_cases(shipped: Drive) -> list[tuple[JointDrive, float, float]]:
    """(joint, safety factor, w_top): the shipped joints at the scenarios' speed limits and
    beyond them (where the viscous friction has eaten most of the limit), and the made-up
    joint ending at a curve point and inside a piece."""
    made = made_up_joint()
    return [
        (shipped.joints[0], shipped.safety_factor, 1.0),
        (shipped.joints[1], shipped.safety_factor, 1.5),
        (shipped.joints[0], shipped.safety_factor, 8.0),
        (shipped.joints[1], 1.0, 5.0),
        (made, 1.5, made.top_speed_rad_s),
        (made, 1.2, 0.6 * made.top_speed_rad_s),
        (made, 1.5, 0.05 * made.top_speed_rad_s),
    ]


@pytest.fixture(scope="module")
def shipped_drive(case1: Scenario) -> Drive:
    assert case1.drive is not None
    return case1.drive


@pytest.mark.parametrize("index", range(7))
def test_the_limit_line_lies_below_the_exact_limit_and_reports_its_largest_gap(
    shipped_drive: Drive, index: int
) -> None:
    jd, sf, w_top = fit_cases(shipped_drive)[index]
    fit = fit_torque_limit(jd, sf, w_top)
    w = speed_grid(jd, w_top)
    exact = limit_by_hand(jd, sf, w)
    np.testing.assert_allclose(torque_limit_nm(jd, sf, w), exact, rtol=0, atol=1e-12)
    gap = exact - fit(w)
    assert gap.min() >= 0.0, f"the line is above the limit by {-gap.min():.3g} N m"
    assert fit.error_nm == pytest.approx(gap.max(), abs=1e-9)
    assert fit.beta_nms2 >= 0.0
    assert fit.w_top_rad_s == w_top and fit.safety_factor == sf


@pytest.mark.parametrize("index", range(7))
def test_no_line_below_the_limit_has_a_larger_mean(shipped_drive: Drive, index: int) -> None:
    """Brute force over the slope: for each beta the highest line alpha - beta w^2 below the
    grid's limit, and its mean over [0, w_top]; the fit's mean is the best of them."""
    jd, sf, w_top = fit_cases(shipped_drive)[index]
    fit = fit_torque_limit(jd, sf, w_top)
    w = speed_grid(jd, w_top, n=4001)
    exact = limit_by_hand(jd, sf, w)

    def best_mean(betas: np.ndarray) -> tuple[float, float]:
        alphas = (exact[None, :] + betas[:, None] * w[None, :] ** 2).min(axis=1)
        means = alphas - betas * w_top**2 / 3.0
        return float(means.max()), float(betas[np.argmax(means)])

    top = 3.0 * (exact[0] - exact.min()) / w_top**2
    step = top / 1000
    best, beta = best_mean(np.linspace(0.0, top, 1001))
    best, beta = best_mean(np.linspace(max(beta - step, 0.0), beta + step, 2001))
    mean = fit.alpha_nm - fit.beta_nms2 * w_top**2 / 3.0
    # Within what the grids can hide: a line below the limit at the grid's points only may
    # rise above it between them, by about beta h^2 / 4 at a spacing h.
    assert best - 1e-6 <= mean <= best + 1e-6


def test_the_fit_refuses_a_range_beyond_the_curve(shipped_drive: Drive) -> None:
    jd = shipped_drive.joints[1]
    with pytest.raises(ValueError, match="elbow"):
        fit_torque_limit(jd, shipped_drive.safety_factor, 1.01 * jd.top_speed_rad_s)
    with pytest.raises(ValueError, match="elbow"):
        fit_torque_limit(jd, shipped_drive.safety_factor, 0.0)


def test_the_fit_is_reported_in_the_trajectory(paths) -> None:
    scenario, q, xy = paths["case1_bezier"]
    trajectory = trajectory_from_path(
        scenario.arm, q, xy, {}, time_law="torque", drive=scenario.drive
    )
    limits = speed_limits_rad_s(scenario.arm, scenario.drive)
    for joint, entry, jd, w_top in zip(
        (0, 1), trajectory.meta["torque_fit"], scenario.drive.joints, limits, strict=True
    ):
        assert TorqueFit(**entry) == fit_torque_limit(jd, scenario.drive.safety_factor, w_top)
        assert trajectory.meta["torque_fit_error_nm"][joint] == entry["error_nm"]
    assert trajectory.meta["torque_safety_factor"] == scenario.drive.safety_factor


# --- the constant law ------------------------------------------------------------------


@pytest.mark.parametrize("planner", PLANNERS)
def test_the_constant_law_ignores_the_drive(paths, planner: str) -> None:
    scenario, q, xy = paths[f"case1_{planner}"]
    t, q_t = time_parameterise(scenario.arm, q, xy)
    for drive in (None, scenario.drive, heavier(scenario.drive, 20.0)):
        trajectory = trajectory_from_path(scenario.arm, q, xy, {}, time_law="constant", drive=drive)
        np.testing.assert_array_equal(trajectory.time_s, t)
        np.testing.assert_array_equal(trajectory.q_rad, q_t)
        assert trajectory.meta["time_law"] != TORQUE_LAW
        assert "torque_fit" not in trajectory.meta


def test_an_unknown_time_law_is_refused(paths) -> None:
    scenario, q, xy = paths["case1_bezier"]
    with pytest.raises(ValueError, match="time_law"):
        trajectory_from_path(scenario.arm, q, xy, {}, time_law="fastest")


def test_a_timing_the_slow_downs_cannot_bring_within_the_limits_is_refused(
    paths, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A torque check ten times as strict as the one the law was built for: one slow-down
    # cannot reach it, and the law says so instead of returning what it has.
    import harness.core.torque_law as law

    exact = law.torque_check

    def strict(*args, **kwargs):  # type: ignore[no-untyped-def]
        report = exact(*args, **kwargs)
        joints = tuple(dataclasses.replace(j, min_margin=j.min_margin / 10) for j in report.joints)
        return dataclasses.replace(report, joints=joints)

    monkeypatch.setattr(law, "torque_check", strict)
    monkeypatch.setattr(law, "_ROUNDS", 1)
    scenario, q, xy = paths["case1_bezier"]
    with pytest.raises(ValueError, match=r"cannot be timed within the motors' limits"):
        time_parameterise_torque(scenario.arm, scenario.drive, q, xy)

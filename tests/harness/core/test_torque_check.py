"""The torque check: required torques from the samples against pull-out torque at each step
rate, compared with a plain loop that shares none of its code."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from harness.core.drive import load_drive
from harness.core.kinematics import Arm
from harness.core.torque import joint_rates, torque_check

ARM = Arm(link_lengths=(30.0, 20.0))


def motion(n: int = 400, duration: float = 2.0, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A smooth random joint motion on an uneven time grid."""
    rng = np.random.default_rng(seed)
    t = np.sort(np.concatenate([[0.0, duration], rng.uniform(0.0, duration, n - 2)]))
    w = rng.uniform(0.5, 3.0, (3, 2))
    q = np.stack(
        [0.8 + sum(0.3 * np.sin(w[k, j] * t + k) for k in range(3)) for j in range(2)], axis=1
    )
    q[:, 1] -= 1.5
    return t, q


def by_hand(t: np.ndarray, q: np.ndarray) -> list[tuple[float, float]]:
    """Each joint's smallest margin, sample by sample, from the 2R formulas written out."""
    drive = load_drive()
    (a, b), (s, e) = drive.links, drive.joints
    l1 = 0.3
    worst = [math.inf, math.inf]
    when = [0.0, 0.0]
    n = len(t)
    for i in range(n):
        lo, hi = max(i - 1, 0), min(i + 1, n - 1)
        qd = [(q[hi][j] - q[lo][j]) / (t[hi] - t[lo]) if 0 < i < n - 1 else 0.0 for j in (0, 1)]
        if i == 0:
            qd = [(q[1][j] - q[0][j]) / (t[1] - t[0]) for j in (0, 1)]
        if i == n - 1:
            qd = [(q[i][j] - q[i - 1][j]) / (t[i] - t[i - 1]) for j in (0, 1)]
        k = min(max(i, 1), n - 2)
        h1, h2 = t[k] - t[k - 1], t[k + 1] - t[k]
        qdd = [
            2.0 * ((q[k + 1][j] - q[k][j]) / h2 - (q[k][j] - q[k - 1][j]) / h1) / (h1 + h2)
            for j in (0, 1)
        ]
        if 0 < i < n - 1:  # the uneven-grid central speed
            qd = [
                ((q[i][j] - q[i - 1][j]) / h1 * h2 + (q[i + 1][j] - q[i][j]) / h2 * h1) / (h1 + h2)
                for j in (0, 1)
            ]
        c2, s2 = math.cos(q[i][1]), math.sin(q[i][1])
        m11 = (
            a.inertia_kgm2 + a.mass_kg * a.com_m**2 + b.inertia_kgm2
            + b.mass_kg * (l1**2 + b.com_m**2 + 2 * l1 * b.com_m * c2)
            + s.motor.rotor_inertia_kgm2
        )  # fmt: skip
        m12 = b.inertia_kgm2 + b.mass_kg * (b.com_m**2 + l1 * b.com_m * c2)
        m22 = b.inertia_kgm2 + b.mass_kg * b.com_m**2 + e.motor.rotor_inertia_kgm2
        hh = b.mass_kg * l1 * b.com_m * s2
        tau = [
            m11 * qdd[0] + m12 * qdd[1] - hh * (2 * qd[0] * qd[1] + qd[1] ** 2)
            + s.damping_nms * qd[0],
            m12 * qdd[0] + m22 * qdd[1] + hh * qd[0] ** 2 + e.damping_nms * qd[1],
        ]  # fmt: skip
        for j, jd in enumerate((s, e)):
            rate = abs(qd[j]) * 200 / (2 * math.pi)
            xs = [0.0, *jd.motor.pullout_rate_hz]
            ys = [jd.motor.holding_torque_nm, *jd.motor.pullout_torque_nm]
            avail = 0.0 if rate > xs[-1] else float(np.interp(rate, xs, ys))
            margin = avail / abs(tau[j]) if abs(tau[j]) > 1e-12 else math.inf
            if margin < worst[j]:
                worst[j], when[j] = margin, t[i]
    return list(zip(worst, when, strict=True))


@pytest.mark.parametrize("seed", [3, 4])
def test_margins_equal_a_sample_by_sample_loop(seed) -> None:
    t, q = motion(seed=seed)
    report = torque_check(load_drive(), ARM, t, q)
    for j, (margin, when) in zip(report.joints, by_hand(t, q), strict=True):
        assert j.min_margin == pytest.approx(margin, rel=1e-9)
        assert j.min_margin_time_s == when


def test_second_differences_are_exact_for_a_quadratic_on_an_uneven_grid() -> None:
    t = np.array([0.0, 0.1, 0.25, 0.3, 0.7, 1.0])
    q = np.stack([3.0 * t**2 - t + 1.0, -2.0 * t**2], axis=1)
    qd, qdd = joint_rates(t, q)
    np.testing.assert_allclose(qdd, np.tile([6.0, -4.0], (6, 1)), atol=1e-9)
    np.testing.assert_allclose(qd[1:-1], np.stack([6 * t - 1, -4 * t], 1)[1:-1], atol=1e-9)


def test_a_motion_k_times_as_fast_needs_k_squared_the_inertial_torque() -> None:
    drive = load_drive()
    frictionless = dataclasses.replace(
        drive,
        joints=tuple(dataclasses.replace(j, damping_nms=0.0) for j in drive.joints),  # type: ignore[arg-type]
    )
    t, q = motion()
    slow = torque_check(frictionless, ARM, t, q)
    fast = torque_check(frictionless, ARM, t / 3.0, q)
    for a, b in zip(slow.joints, fast.joints, strict=True):
        assert b.peak_required_nm == pytest.approx(9.0 * a.peak_required_nm, rel=1e-9)
    assert fast.margin < slow.margin


def test_a_speed_beyond_the_pull_out_curve_has_no_torque_and_is_refused() -> None:
    drive = load_drive()
    top = drive.joints[1].top_speed_rad_s
    t = np.linspace(0.0, 1.0, 101)
    q = np.stack([np.full_like(t, 1.0), -1.0 + 1.2 * top * t], axis=1)  # elbow beyond the curve
    report = torque_check(drive, ARM, t, q)
    assert not report.ok and report.worst.joint == "elbow"
    assert report.worst.available_at_min_nm == 0.0
    assert "beyond the pull-out curve's last point" in report.refusal()

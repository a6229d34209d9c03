"""The torque check before every run: ``python -m hw.replay`` prints each joint's peak torque,
the pull-out torque then and the smallest margin, and refuses a motion below the safety factor
before any port is opened."""

from __future__ import annotations

import pytest

from harness.core.kinematics import Arm
from harness.core.torque import torque_check
from harness.core.trajectory import Trajectory, load_trajectory
from hw import preflight, replay, session
from hw.config import load_config
from tests.hw.fast_motion import relaxed_config, sped_up


@pytest.fixture
def no_port(monkeypatch) -> list[object]:
    opened: list[object] = []
    monkeypatch.setattr(session, "open_board", lambda *a: opened.append(a))
    return opened


def test_a_dry_run_prints_each_joints_peak_torque_pull_out_torque_and_margin(
    planned, capsys
) -> None:
    path = planned["case1_bezier"]
    assert replay.main([str(path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    config = load_config()
    t = load_trajectory(path)
    report = preflight.check_torque(t, config)
    for j in report.joints:
        assert f"{j.joint:8s} peak {j.peak_required_nm:.3f} N m at {j.peak_time_s:.3f} s" in out
        assert f"smallest margin {j.min_margin:.2f}" in out
    assert f"margin {report.margin:.2f}: ok" in out


def test_a_motion_too_fast_for_the_motors_is_refused_naming_joint_time_and_torques(
    planned, tmp_path, capsys, no_port
) -> None:
    config_path = relaxed_config(tmp_path)
    config = load_config(config_path)
    normal, fast = planned["case1_bezier"], sped_up(planned["case1_bezier"], 6.0)
    # Within every speed, acceleration and step-rate limit of this configuration:
    assert replay.main([str(normal), "--config", str(config_path), "--dry-run"]) == 0
    capsys.readouterr()
    code = replay.main([str(fast), "--config", str(config_path), "--port", "/dev/null"])
    err = capsys.readouterr().err
    assert code == 1 and no_port == []
    t = load_trajectory(fast)
    assert config.drive is not None
    report = torque_check(config.drive, Arm((30.0, 20.0)), t.time_s, t.q_rad)
    worst = report.worst
    assert not report.ok
    assert str(fast) in err and "refusing" in err
    assert (
        f"the {worst.joint} needs {worst.required_at_min_nm:.3f} N m at "
        f"{worst.min_margin_time_s:.3f} s" in err
    )
    assert f"is {worst.available_at_min_nm:.3f} N m" in err


@pytest.mark.parametrize(("factor", "accepted"), [(1.0, True), (20.0, False)])
def test_the_safety_factor_comes_from_the_hardware_record(
    planned, tmp_path, capsys, no_port, factor, accepted
) -> None:
    config_path = relaxed_config(tmp_path, safety_factor=factor)
    path = planned["case1_bezier"]
    margin = preflight.check_torque(load_trajectory(path), load_config()).margin
    assert 1.0 < margin < 20.0  # so that the two factors fall on either side
    code = replay.main([str(path), "--config", str(config_path), "--dry-run"])
    assert (code == 0) is accepted
    assert ("below the safety factor 20" in capsys.readouterr().err) is not accepted


def test_the_arm_of_a_trajectory_without_its_scenario_is_fitted_to_its_tip_path(planned) -> None:
    t: Trajectory = load_trajectory(planned["case2_nurbs"])
    l1, l2 = preflight.link_lengths_of(t)
    assert l1 == pytest.approx(30.0, abs=1e-6) and l2 == pytest.approx(20.0, abs=1e-6)


def test_the_dry_run_predicts_the_steps_in_the_stepper_physics(planned, capsys) -> None:
    assert replay.main([str(planned["case1_bezier"]), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "stepper physics over" in out and "lost full steps 0 / 0" in out
    assert "no step lost" in out


def test_a_motion_the_torque_check_passes_but_the_motors_cannot_follow_is_refused(
    planned, tmp_path, capsys, no_port
) -> None:
    # At a safety factor of 1 the torque check lets the case-1 Bezier run three times as fast
    # through (its margin is 1.04), but the shoulder's rotor, ringing on its magnetic spring,
    # slips: the physics refuses it before a port is opened.
    config_path = relaxed_config(tmp_path, safety_factor=1.0)
    config = load_config(config_path)
    fast = sped_up(planned["case1_bezier"], 3.0, tmp_path)
    t = load_trajectory(fast)
    assert config.drive is not None
    assert torque_check(config.drive, Arm((30.0, 20.0)), t.time_s, t.q_rad).ok
    code = replay.main([str(fast), "--config", str(config_path), "--port", "/dev/null"])
    err = capsys.readouterr().err
    assert code == 1 and no_port == []
    assert str(fast) in err and "STEPS LOST" in err
    assert "predicts that the shoulder motor slips" in err and "refusing" in err

"""The stepper physics in the twin: driven by the firmware's own pulses from the simulated UNO's
pin log, and the twin's verdict when the physics loses steps."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from harness.bench.run import plan_scenario
from harness.core.kinematics import forward_kinematics
from harness.core.scenario_file import load_scenario
from harness.core.timelaw import time_parameterise
from harness.core.trajectory import Trajectory
from harness.sim.model import build_model
from harness.sim.replay import load_replay_inputs
from hw import replay
from hw.config import load_config
from hw.errors import LimitError
from hw.pinlog import PinLog
from hw.plan import TICK_HZ, plan_steps
from hw.twin.cli import TABLE_HEADER, table_row
from hw.twin.compare import compare
from hw.twin.simulate import simulate
from hw.twin.stepper import commanded_from_plan, stepper_replay
from tests.conftest import SCENARIOS
from tests.hw.fast_motion import relaxed_config, sped_up
from tests.hw.simboard import FAST_SIM

CONFIG = load_config()


def test_the_firmwares_pulses_lose_no_step_in_the_stepper_physics(planned) -> None:
    trajectory, scenario, model = load_replay_inputs(planned["case1_bezier"])
    run = simulate(trajectory, CONFIG, scenario, model, sim_speed=FAST_SIM)
    report = run.report
    physics = report.stepper
    assert physics is not None and report.complete
    assert physics.lost_steps == (0, 0) and not physics.lost_any
    assert max(physics.max_load_angle_deg) < 30.0
    # It ran on the pin log's motion: its commands are the executed poses, to the end.
    np.testing.assert_allclose(physics.q_cmd_rad[-1], report.motion.q_rad[-1], rtol=0, atol=0)
    assert physics.duration_s == pytest.approx(report.motion.time_s[-1] + 0.3, abs=1e-3)
    # The pulses keep to the plan within microseconds: the physics says what the plan's
    # own step times say, within a degree of load angle.
    plan = plan_steps(CONFIG, trajectory.time_s, trajectory.q_rad)
    from_plan = stepper_replay(model, CONFIG.drive, *commanded_from_plan(plan))
    np.testing.assert_allclose(physics.max_load_angle_deg, from_plan.max_load_angle_deg, atol=1.0)
    assert "no step lost" in report.summary() and report.consistent
    row = table_row(report, "case1_bezier")
    assert row.count("|") == TABLE_HEADER.splitlines()[0].count("|")
    assert "| 0 / 0 |" in row and row.endswith("| yes | yes |")


def test_pulses_too_fast_for_the_motors_make_the_twin_inconsistent() -> None:
    # A configuration that lets the plan through (its speed and acceleration limits raised,
    # the step rate kept), and a perfect board that steps it on time: the pulses themselves
    # are right, but the motors cannot follow them.
    scenario = load_scenario(SCENARIOS / "case1.toml")
    run = plan_scenario(scenario, "bezier")
    arm = dataclasses.replace(scenario.arm, max_acceleration=(80.0, 400.0), max_velocity=(8, 15))
    time_s, q_rad = time_parameterise(arm, run.plan.check.q, run.plan.path.xy)
    axes = tuple(
        dataclasses.replace(ax, max_velocity_rad_s=20.0, max_acceleration_rad_s2=1000.0)
        for ax in CONFIG.axes
    )
    config = dataclasses.replace(CONFIG, axes=axes)
    plan = plan_steps(config, time_s, q_rad, moves_per_s=math.inf)
    pins = PinLog(
        tuple(ax.step_ticks / (TICK_HZ / 1e6) + 1000.0 for ax in plan.axes),  # type: ignore[arg-type]
        tuple(ax.step_dirs for ax in plan.axes),  # type: ignore[arg-type]
        np.array([]),
    )
    trajectory = Trajectory(
        time_s=time_s,
        q_rad=q_rad,
        xy_cm=forward_kinematics(scenario.arm, q_rad)[1],
        meta={"scenario": "case1", "planner": "bezier (too fast)"},
    )
    report = compare(trajectory, plan, pins, config, scenario, build_model(scenario))
    assert report.complete and report.within_bound  # the board did what it was told ...
    assert report.stepper is not None and report.stepper.lost_any  # ... the motors did not
    assert not report.steps_kept and not report.consistent
    assert "STEPS LOST" in report.summary() and "NOT consistent" in report.summary()
    assert table_row(report, "too_fast").endswith("| yes | NO |")


def test_one_too_fast_trajectory_is_refused_by_the_dry_run_and_loses_steps_on_the_board(
    planned, tmp_path, capsys
) -> None:
    # The case-1 Bezier run six times as fast, under a configuration whose speed and
    # acceleration limits let it through: only the motors' torque stands in its way.
    config_path = relaxed_config(tmp_path)
    fast = sped_up(planned["case1_bezier"], 6.0, tmp_path)
    assert replay.main([str(fast), "--config", str(config_path), "--dry-run"]) == 1
    assert "refusing" in capsys.readouterr().err
    # The same file on the simulated board: its own pulses, in the stepper physics.
    config = load_config(config_path)
    trajectory, scenario, model = load_replay_inputs(fast)
    report = simulate(trajectory, config, scenario, model, sim_speed=FAST_SIM).report
    assert report.complete and report.within_bound  # the board stepped what it was told ...
    assert report.stepper is not None and report.stepper.lost_any  # ... the motors could not
    assert not report.consistent
    # And the trajectory at its planned speed passes both.
    normal = planned["case1_bezier"]
    assert replay.main([str(normal), "--config", str(config_path), "--dry-run"]) == 0


def test_a_torque_law_trajectory_runs_on_the_shipped_configuration_and_keeps_its_steps(
    tmp_path, capsys
) -> None:
    (tmp_path / "scenarios").mkdir()
    source = tmp_path / "scenarios" / "case1.toml"
    text = (SCENARIOS / "case1.toml").read_text()
    source.write_text(text.replace('time_law = "constant"', 'time_law = "torque"'))
    run = plan_scenario(load_scenario(source), "bezier")
    path = run.trajectory.save(tmp_path / "planned" / "case1_bezier_torque.npz")
    # Its accelerations are beyond the configuration's constant limits: only the torque
    # check holds them.
    with pytest.raises(LimitError, match="acceleration"):
        plan_steps(CONFIG, run.trajectory.time_s, run.trajectory.q_rad)
    assert replay.main([str(path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "timed by the torque law" in out and ": ok" in out
    # On the simulated board, the motors keep every step of it.
    trajectory, scenario, model = load_replay_inputs(path)
    report = simulate(trajectory, CONFIG, scenario, model, sim_speed=FAST_SIM).report
    assert report.stepper is not None and not report.stepper.lost_any
    assert report.complete and report.consistent

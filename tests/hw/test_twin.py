"""The twin: the firmware's STEP pulses, decoded from the pin log, move the MuJoCo arm."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.core.certificate import certify_joint_path
from harness.core.collision import clearance
from harness.sim.replay import load_replay_inputs
from hw.config import load_config
from hw.pinlog import F_CPU, PIN_DIR, PIN_RESET, PIN_STEP, RECORD, PinLog
from hw.plan import TICK_HZ, plan_steps
from hw.twin.compare import compare
from hw.twin.decode import executed_motion
from hw.twin.simulate import simulate
from tests.conftest import ROOT
from tests.hw.simboard import FAST_SIM
from tests.hw.simwait import wait_until

CONFIG = load_config()
PER_RAD = np.array([ax.steps_per_rad for ax in CONFIG.axes])


def _plan_file(folder: Path, scenario: str, planner: str) -> Path:
    subprocess.run(
        [
            *(
                sys.executable,
                "-m",
                "harness",
                "plan",
                str(ROOT / "scenarios" / f"{scenario}.toml"),
            ),
            *("--planner", planner, "--out", str(folder)),
        ],
        check=True,
        capture_output=True,
        cwd=ROOT,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    return folder / f"{scenario}_{planner}.npz"


def _count_steps_by_hand(pin_log: Path, at_us: np.ndarray) -> np.ndarray:
    """The oracle: walk the raw records one by one, counting rising STEP edges signed by the
    DIR level; the position of each axis at each time in ``at_us``, shape (T, 2) [steps]."""
    records = np.fromfile(pin_log, dtype=RECORD).tolist()
    out = np.zeros((len(at_us), 2), dtype=np.int64)
    for a in (0, 1):
        position, dir_high, k = 0, False, 0
        for cycle, pin, level in records:
            t_us = cycle / (F_CPU / 1e6)
            while k < len(at_us) and at_us[k] < t_us:
                out[k, a] = position
                k += 1
            if pin == PIN_DIR[a]:
                dir_high = bool(level)
            elif pin == PIN_RESET:
                dir_high = False
            elif pin == PIN_STEP[a] and level == 1:
                position += -1 if dir_high else 1
        out[k:, a] = position
    return out


@pytest.fixture(scope="module")
def case1(tmp_path_factory, planned):
    folder = tmp_path_factory.mktemp("twin")
    path = planned["case1_bezier"]
    trajectory, scenario, model = load_replay_inputs(path)
    whole = simulate(trajectory, CONFIG, scenario, model, log_dir=folder, sim_speed=FAST_SIM)
    return path, trajectory, scenario, model, whole, folder / "pins.bin"


def test_executed_angles_equal_an_independent_step_count_of_the_pin_log(case1) -> None:
    _, _trajectory, _, _, run, pin_log = case1
    # The log holds more than STEP/DIR/ENABLE/reset records (the e-stop input, the endstop
    # inputs, each received byte): the decoding must pick its pins out of those.
    pins = set(np.fromfile(pin_log, dtype=RECORD)["pin"].tolist())
    assert {2, 254} <= pins and pins & set(range(9, 20))
    motion = run.report.motion
    start = motion.steps[0]
    probe_s = np.linspace(-0.01, motion.time_s[-1] + 0.01, 400)
    by_hand = _count_steps_by_hand(pin_log, motion.offset_us + probe_s * 1e6)
    np.testing.assert_array_equal(motion.steps_at(probe_s), start + by_hand)
    np.testing.assert_allclose(motion.at(probe_s), (start + by_hand) / PER_RAD, rtol=0, atol=1e-12)
    # ... and the final pose is the board's own counters.
    assert tuple(motion.steps[-1]) == run.board_steps


def test_executed_motion_is_the_plan_within_one_micro_step_plus_the_timing_error(case1) -> None:
    _, trajectory, _, _, run, _ = case1
    report = run.report
    assert report.complete
    motion = report.motion
    # Re-derive the bound here: at every planned sample and every executed edge.
    t = np.union1d(trajectory.time_s, motion.time_s[motion.time_s <= trajectory.time_s[-1]])
    q_plan = np.column_stack(
        [np.interp(t, trajectory.time_s, trajectory.q_rad[:, j]) for j in (0, 1)]
    )
    diff = np.abs(q_plan - motion.at(t)).max(axis=0)
    speed = np.abs(np.gradient(trajectory.q_rad, trajectory.time_s, axis=0)).max(axis=0)
    lag_s = report.max_lag_s
    assert 0 < lag_s < 20e-6  # the simulator's own timing figure
    assert np.all(diff <= 1.0 / np.abs(PER_RAD) + 1.05 * speed * lag_s)
    np.testing.assert_allclose(report.max_joint_difference_rad, diff, rtol=1e-12)
    assert report.within_bound
    # Rounding to the nearest micro-step: the executed pose sits within half a step of the
    # plan at the planned samples, except where a step is due within the timing error.
    at_samples = np.abs(trajectory.q_rad - motion.at(trajectory.time_s))
    assert np.median(at_samples.max(axis=1)) <= 0.5 / np.abs(PER_RAD).min() + 1e-12


def test_executed_motion_is_collision_free_as_the_plan_is_by_mujoco_and_geometry(case1) -> None:
    _, _, scenario, _, run, _ = case1
    report = run.report
    assert report.plan_collision_free
    assert report.executed.mujoco_contact_samples.size == 0
    assert report.executed.geometric_contact_samples.size == 0
    assert report.executed.disagreements.size == 0
    q = report.motion.q_rad
    geometric = clearance(scenario.arm, scenario.obstacles, q).min()
    assert report.min_clearance_cm == pytest.approx(geometric)
    # Between poses, without the twin's bound: the arm moves linearly in joint space from
    # each executed pose to the next. Ten times as many poses, each one's clearance
    # measured, and the motion certificate, which refines each move until its bound is
    # within 1e-3 cm of the smallest clearance found: the twin's bound must lie below both.
    u = np.linspace(0.0, 1.0, 11)[:-1]
    dense = q[:-1, None, :] + u[None, :, None] * np.diff(q, axis=0)[:, None, :]
    dense = np.vstack([dense.reshape(-1, 2), q[-1:]])
    assert dense.shape[0] == 10 * (q.shape[0] - 1) + 1
    dense_min = float(clearance(scenario.arm, scenario.obstacles, dense).min())
    certificate = certify_joint_path(scenario.arm, scenario.obstacles, q)
    assert certificate.ok
    assert certificate.min_clearance_cm <= dense_min <= geometric
    assert 0 < report.min_between_cm <= certificate.min_clearance_cm
    # ... and not far below: no move of one micro-step sweeps more than sweep_cm.
    assert dense_min - report.min_between_cm <= report.sweep_cm
    assert report.executed_collision_free and report.consistent


def test_a_run_cut_short_by_an_emergency_stop_shows_where_the_arm_stopped(case1) -> None:
    _, trajectory, scenario, model, _, _ = case1
    run = simulate(trajectory, CONFIG, scenario, model, stop_at_fraction=0.3)
    report = run.report
    assert not report.complete
    assert tuple(report.motion.steps[-1]) == run.board_steps
    np.testing.assert_allclose(report.stopped_q_rad, np.array(run.board_steps) / PER_RAD)
    expected = clearance(scenario.arm, scenario.obstacles, report.stopped_q_rad[None, :]).min()
    assert report.stopped_clearance_cm == pytest.approx(expected)
    assert 0.1 < report.motion.time_s[-1] < 0.9 * trajectory.duration_s
    assert "run cut short: the arm stopped" in report.summary()
    assert report.within_bound  # up to where it stopped, it followed the plan


def test_an_underrun_shows_where_both_axes_stopped_and_whether_that_pose_is_clear(case1) -> None:

    from hw import protocol as p
    from hw.plan import FLAG_LAST
    from hw.session import open_session

    _, trajectory, scenario, model, _, _ = case1
    plan = plan_steps(CONFIG, trajectory.time_s, trajectory.q_rad)
    with open_session(CONFIG, simulate=True, identify_timeout_s=2.0) as session:
        link = session.link
        link.send(p.cmd_set_position(plan.axes[0].start_steps, plan.axes[1].start_steps))
        link.send(p.cmd_clear())
        link.send(p.cmd_enable(True))
        for a in (0, 1):  # only the first moves: the queue runs dry before the last one
            for interval, count, add, flags in plan.axes[a].moves[:12].tolist():
                link.send(p.cmd_queue_move(a, interval, count, add, flags & ~FLAG_LAST))
        link.send(p.cmd_start(4000))
        link.flush(2.0)
        status = wait_until(link, lambda s: s.state == "error")  # the queue runs dry
        pins = session.finish_simulation()
    assert status.underrun
    report = compare(trajectory, plan, pins, CONFIG, scenario, model)
    assert not report.complete
    assert tuple(report.motion.steps[-1]) == status.position_steps
    expected = clearance(scenario.arm, scenario.obstacles, report.stopped_q_rad[None, :]).min()
    assert report.stopped_clearance_cm == pytest.approx(expected)
    assert report.stopped_clearance_cm > 0
    assert report.within_bound


def _perfect_pins(plan, *, drop_last: int = 0) -> PinLog:
    """A pin log as a perfect board would write it: every step at its planned time."""
    times = tuple(ax.step_ticks / (TICK_HZ / 1e6) + 1000.0 for ax in plan.axes)
    dirs = tuple(ax.step_dirs for ax in plan.axes)
    if drop_last:
        times = (times[0][:-drop_last], times[1])
        dirs = (dirs[0][:-drop_last], dirs[1])
    return PinLog(times, dirs, np.array([]))  # type: ignore[arg-type]


def test_a_perfect_board_is_within_half_a_step_and_a_missed_step_is_seen(case1) -> None:
    _, trajectory, scenario, model, _, _ = case1
    plan = plan_steps(CONFIG, trajectory.time_s, trajectory.q_rad)
    report = compare(trajectory, plan, _perfect_pins(plan), CONFIG, scenario, model)
    assert report.max_lag_s == pytest.approx(0.0, abs=1e-9)
    # Half a step of rounding, and the step times' rounding to whole ticks of the timer.
    speed = np.abs(np.gradient(trajectory.q_rad, trajectory.time_s, axis=0)).max(axis=0)
    assert np.all(report.max_joint_difference_rad <= 0.5 / np.abs(PER_RAD) + speed / TICK_HZ)
    assert report.complete
    short = compare(trajectory, plan, _perfect_pins(plan, drop_last=3), CONFIG, scenario, model)
    assert not short.complete
    assert short.motion.steps[-1, 0] == plan.axes[0].end_steps - 3 * plan.axes[0].step_dirs[-1]


def test_decoding_orders_both_axes_edges_in_time() -> None:
    pins = PinLog(
        (np.array([10.0, 30.0, 50.0]), np.array([20.0, 30.0])),
        (np.array([1, 1, -1]), np.array([-1, -1])),
        np.array([]),
    )  # type: ignore[arg-type]
    motion = executed_motion(pins, CONFIG, (100, -5), offset_us=0.0)
    np.testing.assert_allclose(motion.time_s * 1e6, [0, 10, 20, 30, 50])
    np.testing.assert_array_equal(
        motion.steps, [[100, -5], [101, -5], [101, -6], [102, -7], [101, -7]]
    )


@pytest.mark.parametrize(("scenario", "planner"), [("shapes", "nurbs_uniform")])
def test_other_cases_and_planners_run_through_the_twin(tmp_path, scenario, planner) -> None:
    trajectory, scen, model = load_replay_inputs(_plan_file(tmp_path, scenario, planner))
    report = simulate(trajectory, CONFIG, scen, model, sim_speed=FAST_SIM).report
    assert report.complete and report.within_bound
    assert report.executed_collision_free == report.plan_collision_free


def test_the_command_line_twin_reports_and_draws_both_traces(tmp_path, capsys, planned) -> None:
    from hw.replay import main

    path = planned["case1_bezier"]
    out = tmp_path / "twin"
    args = [str(path), "--sim", "--sim-speed", str(FAST_SIM), "--twin", "--twin-out", str(out)]
    assert main([*args, "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "twin case1 / bezier" in printed and "consistent with the plan" in printed
    assert "step counts exact" in printed
    assert (out / "case1_bezier_twin.png").stat().st_size > 10_000
    if "left planned, right executed" in printed:  # a GL backend started
        from PIL import Image

        with Image.open(out / "case1_bezier_twin.gif") as video:
            assert video.size == (1280, 480)
            assert getattr(video, "n_frames", 1) > 30
    assert not list(out.glob("planar2r-twin-*"))  # its temporary folder is gone


def test_twin_without_the_simulator_is_refused_before_any_port(capsys, planned) -> None:
    from hw.replay import main

    path = planned["case1_bezier"]
    assert main([str(path), "--twin", "--port", "/dev/null"]) == 1
    assert "--twin needs --sim" in capsys.readouterr().err


def test_the_table_command_refuses_a_bad_file_before_running_anything(
    tmp_path, capsys, planned
) -> None:
    from hw.twin.cli import main

    good = planned["case1_bezier"]
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    out = tmp_path / "twin.md"
    assert main([str(good), str(bad), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "bad.npz" in captured.err and "Traceback" not in captured.err
    assert "twin case1" not in captured.out  # nothing ran
    assert not out.exists()


def test_the_table_command_writes_one_row_per_trajectory(case1, tmp_path) -> None:
    from hw.twin.cli import main

    path = case1[0]
    out = tmp_path / "twin.md"
    assert main([str(path), "--out", str(out)]) == 0
    rows = [line for line in out.read_text().splitlines() if line.startswith("| case1_bezier")]
    assert len(rows) == 1
    assert rows[0].endswith("| yes | yes |")

"""The torque metrics of a run: its torque margin and its motion time under the torque law,
in the record, the planner table and its Markdown, and empty where the motors cannot move the
arm."""

from __future__ import annotations

import dataclasses
import math

import pytest

from harness.bench.planner_table import render_planner_markdown, run_planner_table
from harness.bench.run import run_once
from harness.core.scenario import Scenario
from harness.core.torque import torque_check
from planners import build_planner


def _stuck(scenario: Scenario) -> Scenario:
    """The scenario with a shoulder whose dry friction is more than its motor can ever give."""
    drive = scenario.drive
    assert drive is not None
    shoulder = dataclasses.replace(
        drive.joints[0], coulomb_nm=2.0 * drive.joints[0].holding_torque_nm
    )
    return dataclasses.replace(
        scenario, drive=dataclasses.replace(drive, joints=(shoulder, drive.joints[1]))
    )


def test_the_torque_motion_time_is_the_duration_of_the_same_run_timed_by_the_torque_law(
    case2,
) -> None:
    constant = run_once(case2, "bezier").record
    torque = run_once(dataclasses.replace(case2, time_law="torque"), "bezier").unwrap()
    assert constant.metrics["torque_motion_time_s"] == pytest.approx(
        torque.trajectory.duration_s, rel=1e-12
    )
    # The paper's arm is light for its motors: the torque law moves it faster than the
    # assumed constant limits do, and still within the record's safety factor.
    assert constant.metrics["torque_motion_time_s"] < constant.motion_time_s
    t = torque.trajectory
    margin = torque_check(case2.drive, case2.arm, t.time_s, t.q_rad).margin
    assert margin >= case2.drive.safety_factor
    record = run_once(dataclasses.replace(case2, time_law="torque"), "bezier").record
    assert record.metrics["torque_margin"] == pytest.approx(margin, rel=1e-12)
    assert record.metrics["torque_motion_time_s"] == record.motion_time_s


def test_a_drive_that_cannot_move_the_arm_has_no_torque_time_and_a_margin_below_one(
    case2,
) -> None:
    record = run_once(_stuck(case2), "bezier").record
    assert record.success  # the constant law still times the path; hw.replay would refuse it
    assert math.isnan(record.metrics["torque_motion_time_s"])
    assert record.metrics["torque_margin"] < 1.0


def test_the_planner_table_shows_the_smallest_margin_and_the_torque_time(case2) -> None:
    def planners_for(sc):  # type: ignore[no-untyped-def]
        return {"bezier": build_planner(sc, "bezier"), "astar": build_planner(sc, "astar")}

    table = run_planner_table([case2], planners_for=planners_for, repeats=1)
    text = render_planner_markdown(table)
    header = next(line for line in text.splitlines() if line.startswith("| case | planner"))
    cells = [c.strip() for c in header.strip("|").split("|")]
    margin_at, time_at = cells.index("torque margin"), cells.index("motion time, torque law [s]")
    for row in table.rows:
        run = table.examples["case2"][row.planner]
        t = run.trajectory
        want = torque_check(case2.drive, case2.arm, t.time_s, t.q_rad).margin
        assert row.torque_margin == pytest.approx(want, rel=1e-12)
        line = next(
            line for line in text.splitlines() if line.startswith(f"| case2 | {row.planner} |")
        )
        got = [c.strip() for c in line.strip("|").split("|")]
        assert got[margin_at] == f"{want:.2f}"
        assert float(got[time_at]) == pytest.approx(row.torque_motion_time_s, abs=5e-4)
        assert row.torque_motion_time_s < row.motion_time_s

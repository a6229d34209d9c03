"""Elbow-down end to end: a scenario file, a plan, a trajectory file, MuJoCo's replay of it.

The scenario is Case 2 mirrored in the y axis. A mirror maps an elbow-up pose (theta1,
theta2) onto the elbow-down pose (pi - theta1, -theta2), so the oracle for every step is
Case 2's elbow-up run: the same motion time, mirrored joint angles, the same clearance.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from harness.bench.run import plan_scenario
from harness.core.kinematics import Elbow
from harness.core.scenario_file import load_scenario
from harness.sim.replay import kinematic_replay, load_replay_inputs
from tests.conftest import DATA
from tests.oracles import fk_loop

MIRRORED = DATA / "case2_mirrored_elbow_down.toml"


@pytest.mark.parametrize("planner", ["bezier", "nurbs"])
def test_an_elbow_down_plan_is_the_mirror_of_the_elbow_up_one(case2, planner: str) -> None:
    scenario = load_scenario(MIRRORED)
    assert scenario.arm.elbow is Elbow.DOWN
    down = plan_scenario(scenario, planner).trajectory
    up = plan_scenario(case2, planner).trajectory
    assert down.duration_s == pytest.approx(up.duration_s, rel=1e-9)
    np.testing.assert_allclose(down.q_rad[:, 0], math.pi - up.q_rad[:, 0], atol=1e-9)
    np.testing.assert_allclose(down.q_rad[:, 1], -up.q_rad[:, 1], atol=1e-9)
    assert np.all(down.q_rad[:, 1] > 0.0)  # elbow-down: theta2 >= 0 all the way
    np.testing.assert_allclose(down.xy_cm, fk_loop(scenario.arm.link_lengths, down.q_rad))
    np.testing.assert_allclose(down.xy_cm[[0, -1]], [scenario.start, scenario.goal], atol=1e-9)


@pytest.mark.parametrize("planner", ["bezier", "nurbs"])
def test_an_elbow_down_trajectory_file_replays_in_mujoco_without_contact(
    tmp_path, planner: str
) -> None:
    scenario = load_scenario(MIRRORED)
    run = plan_scenario(scenario, planner)
    path = run.trajectory.save(tmp_path / f"{scenario.name}_{planner}.npz")
    trajectory, replayed, arm_model = load_replay_inputs(path)
    assert trajectory.meta["configuration"] == "elbow-down"
    report = kinematic_replay(arm_model, replayed, trajectory.q_rad)
    assert report.mujoco_contact_samples.size == report.geometric_contact_samples.size == 0
    assert report.disagreements.size == 0
    assert report.max_clearance_difference_cm < 1e-3
    # MuJoCo puts the elbow on the clockwise side of the base-to-tip line, as elbow-down must.
    data = mujoco.MjData(arm_model.model)
    tool = arm_model.model.site("tool").id
    for q in trajectory.q_rad[:: max(1, len(trajectory.q_rad) // 20)]:
        data.qpos[:2] = q
        mujoco.mj_kinematics(arm_model.model, data)
        tip = data.site_xpos[tool][:2]
        elbow = data.xpos[arm_model.model.body("link2").id][:2]
        assert tip[0] * elbow[1] - tip[1] * elbow[0] < 0.0

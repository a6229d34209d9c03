"""MuJoCo replay: contacts agree with the geometric analysis sample by sample; physics."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

from harness.core.errors import TrajectoryFileError
from harness.core.kinematics import inverse_kinematics
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import Trajectory, load_trajectory
from harness.sim.model import build_model, mujoco_link_distance
from harness.sim.replay import dynamic_replay, kinematic_replay, load_replay_inputs
from planners.curves import StraightLinePlanner
from tests.conftest import PLANNED, SCENARIOS


@pytest.mark.parametrize("name", PLANNED)
def test_every_planned_trajectory_agrees_with_mujoco_at_every_sample(name: str, planned) -> None:
    trajectory, scenario, arm_model = load_replay_inputs(planned[name])
    report = kinematic_replay(arm_model, scenario, trajectory.q_rad)
    assert report.mujoco_contact.shape == (len(trajectory.time_s), 2, 4)
    assert report.disagreements.size == 0
    assert report.mujoco_contact_samples.size == report.geometric_contact_samples.size == 0
    assert report.max_clearance_difference_cm < 1e-3


@pytest.mark.parametrize("file", ["case1.toml", "case2.toml", "shapes.toml"])
def test_a_path_through_obstacles_is_flagged_by_both_at_the_same_samples(file: str) -> None:
    scenario = load_scenario(SCENARIOS / file)
    if file == "shapes.toml":  # its obstacles lie off the straight line: move the goal
        scenario = dataclasses.replace(scenario, goal=(-28.0, 18.0))
    path = StraightLinePlanner("line").generate(scenario)
    q = inverse_kinematics(scenario.arm, path.xy, check=False)
    report = kinematic_replay(build_model(scenario), scenario, q)
    assert report.geometric_contact_samples.size > 10
    np.testing.assert_array_equal(report.mujoco_contact_samples, report.geometric_contact_samples)
    np.testing.assert_array_equal(report.mujoco_contact, report.geometric_contact)
    assert report.disagreements.size == 0


def test_distance_sensors_equal_mujocos_pairwise_distance(case2) -> None:
    arm_model = build_model(case2)
    m = arm_model.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    q = np.column_stack([rng.uniform(0, np.pi, 200), rng.uniform(-2.4, 2.4, 200)])
    got = mujoco_link_distance(arm_model, q)
    for i, pose in enumerate(q):
        d.qpos[:2] = pose
        mujoco.mj_kinematics(m, d)
        for k, link in enumerate(arm_model.link_geoms):
            for j, ob in enumerate(arm_model.obstacle_geoms):
                want = mujoco.mj_geomDistance(m, d, link, ob, 1.0, None) * 100.0
                assert got[i, k, j] == pytest.approx(want + arm_model.radius_offset_cm, abs=1e-9)


def test_planned_trajectories_are_followable_by_the_motors(planned) -> None:
    trajectory, _, arm_model = load_replay_inputs(planned["case2_bezier"])
    report = dynamic_replay(arm_model, trajectory)
    assert report.followable
    assert np.all(report.max_tracking_error_mrad < 5.0)
    assert np.all(report.peak_torque_nm < report.torque_limit_nm)
    # The simulated arm ends where the trajectory ends.
    np.testing.assert_allclose(report.q_rad[-1], trajectory.q_rad[-1], atol=2e-3)


def test_a_trajectory_too_fast_for_the_motors_is_flagged(planned) -> None:
    trajectory, _, arm_model = load_replay_inputs(planned["case2_bezier"])
    fast = dataclasses.replace(trajectory, time_s=trajectory.time_s / 6.0)
    report = dynamic_replay(arm_model, fast)
    assert not report.followable
    assert report.saturated.any() or np.any(report.max_tracking_error_mrad > 31.4)


def _copy_with(src: Path, tmp_path: Path, name: str, **changes) -> Path:
    with np.load(src) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(str(arrays["meta_json"]))
    meta.update(changes.pop("meta", {}))
    arrays["meta_json"] = np.array(json.dumps(meta))
    arrays.update(changes)
    out = tmp_path / name
    np.savez(out, **arrays)
    return out


def test_a_missing_scenario_file_is_an_error(tmp_path: Path, planned) -> None:
    moved = tmp_path / "elsewhere" / "t.npz"
    moved.parent.mkdir()
    shutil.copy(planned["case2_bezier"], moved)
    with pytest.raises(TrajectoryFileError, match="does not exist"):
        load_replay_inputs(moved)


def test_a_changed_scenario_is_an_error(tmp_path: Path, planned) -> None:
    path = _copy_with(
        planned["case2_bezier"],
        tmp_path,
        "t.npz",
        meta={"scenario_file": str(SCENARIOS / "case2.toml"), "scenario_sha256": "0" * 64},
    )
    with pytest.raises(TrajectoryFileError, match="has changed since"):
        load_replay_inputs(path)


def test_joint_angles_outside_the_model_limits_are_an_error(tmp_path: Path, planned) -> None:
    traj = load_trajectory(planned["case2_bezier"])
    q = traj.q_rad.copy()
    q[7, 1] = -3.0  # beyond the elbow's -2.4189 rad
    Trajectory(traj.time_s, q, traj.xy_cm, traj.meta, traj.scenario_file).save(tmp_path / "t.npz")
    with pytest.raises(TrajectoryFileError, match=r"sample 7: elbow angle -3\.0000 rad is outside"):
        load_replay_inputs(tmp_path / "t.npz")

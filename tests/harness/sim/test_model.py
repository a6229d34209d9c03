"""The MuJoCo model: it compiles and steps cleanly, and its distances equal the geometric ones."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from harness.core.collision import link_clearance
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import load_trajectory
from harness.sim.model import ModelError, build_model, mujoco_link_distance
from tests.conftest import ROOT, SCENARIOS

# mj_geomDistance agrees with the geometric clearance to about 1e-4 cm (the convex solver's
# tolerance on penetration depths); outside obstacles the two are equal to 1e-6 cm.
DISTANCE_TOLERANCE_CM = 1e-3


def test_scene_compiles_and_steps_a_second_without_warnings(case2) -> None:
    model = build_model(case2).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert not np.any(data.warning.number), data.warning.number
    assert np.all(np.isfinite(data.qpos))


def test_model_names_are_the_api() -> None:
    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "planar2r.xml"))
    for kind, names in (
        (mujoco.mjtObj.mjOBJ_JOINT, ["shoulder", "elbow"]),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, ["shoulder", "elbow"]),
        (mujoco.mjtObj.mjOBJ_SITE, ["tool"]),
        (mujoco.mjtObj.mjOBJ_KEY, ["home"]),
    ):
        for name in names:
            assert mujoco.mj_name2id(model, kind, name) >= 0, name


@pytest.mark.parametrize("file", ["case2.toml", "shapes.toml"])
@pytest.mark.parametrize("radius", [0.0, 1.0])
def test_mujoco_distance_equals_geometric_clearance(file: str, radius: float) -> None:
    sc = load_scenario(SCENARIOS / file)
    sc = dataclasses.replace(sc, arm=dataclasses.replace(sc.arm, link_radius=radius))
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(0, np.pi, 1000), rng.uniform(-2.4, 2.4, 1000)])
    got = mujoco_link_distance(build_model(sc), q)
    link1, link2 = link_clearance(sc.arm, sc.obstacles, q)
    want = np.stack([link1, link2], axis=1)
    assert np.any(want < 0) and np.any(want > 0)
    np.testing.assert_allclose(got, want, atol=DISTANCE_TOLERANCE_CM)


def test_the_tool_site_is_where_forward_kinematics_puts_the_tip(case2) -> None:
    from harness.core.kinematics import forward_kinematics

    am = build_model(case2)
    data = mujoco.MjData(am.model)
    q = np.array([0.7, -1.1])
    data.qpos[:2] = q
    mujoco.mj_kinematics(am.model, data)
    _, tip = forward_kinematics(case2.arm, q)
    np.testing.assert_allclose(data.site("tool").xpos[:2] * 100.0, tip, atol=1e-9)


@pytest.mark.parametrize("name", ["case1_bezier", "case2_nurbs"])
def test_planned_trajectories_agree_on_contact_at_every_sample(name: str, planned) -> None:
    traj = load_trajectory(planned[name])
    sc = load_scenario(traj.scenario_file)
    got = mujoco_link_distance(build_model(sc), traj.q_rad)
    link1, link2 = link_clearance(sc.arm, sc.obstacles, traj.q_rad)
    want = np.stack([link1, link2], axis=1)
    np.testing.assert_array_equal(got <= 0.0, want <= 0.0)
    assert not np.any(want <= 0.0)


def test_a_scene_that_does_not_compile_names_the_file(case2, tmp_path: Path) -> None:
    bad = tmp_path / "scene.xml"
    bad.write_text("<mujoco><worldbody><geom type='nonsense'/></worldbody></mujoco>")
    with pytest.raises(ModelError, match=str(bad)):
        build_model(case2, scene=bad)

"""Time law and trajectory files: limits respected, path followed, bad files refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from harness.bench.run import plan_scenario
from harness.core.errors import TrajectoryFileError
from harness.core.geometry import point_segment_distance
from harness.core.kinematics import forward_kinematics
from harness.core.timelaw import time_parameterise
from harness.core.trajectory import load_trajectory
from tests.oracles import fk_loop

#: The planners whose runs the tests below read: the paper's curves.
CURVES = ("bezier", "nurbs", "nurbs_uniform")


@pytest.fixture(scope="module")
def runs(case2):
    return {name: plan_scenario(case2, name) for name in CURVES}


@pytest.mark.parametrize("name", CURVES)
@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_speeds_and_accelerations_stay_within_the_joint_limits(case2, runs, name, dt) -> None:
    plan = runs[name].plan
    t, q = time_parameterise(case2.arm, plan.check.q, plan.path.xy, dt=dt)
    h = t[1] - t[0]
    assert h <= dt
    np.testing.assert_allclose(np.diff(t), h, rtol=1e-9)
    v = np.abs(np.diff(q, axis=0)) / h
    a = np.abs(np.diff(q, 2, axis=0)) / h**2
    assert np.all(v.max(axis=0) <= np.asarray(case2.arm.max_velocity))
    assert np.all(a.max(axis=0) <= np.asarray(case2.arm.max_acceleration))
    # Time-optimal: some joint actually reaches a limit.
    ratio = max(
        (v.max(axis=0) / case2.arm.max_velocity).max(),
        (a.max(axis=0) / case2.arm.max_acceleration).max(),
    )
    assert ratio > 0.95


def test_trajectory_starts_and_ends_at_rest_on_the_path(case2, runs) -> None:
    traj = runs["bezier"].trajectory
    np.testing.assert_allclose(traj.xy_cm[[0, -1]], [case2.start, case2.goal], atol=1e-9)
    h = traj.time_s[1] - traj.time_s[0]
    assert np.all(np.abs(traj.q_rad[1] - traj.q_rad[0]) / h < 0.05)
    assert np.all(np.abs(traj.q_rad[-1] - traj.q_rad[-2]) / h < 0.05)
    # xy_cm is the tip of q_rad: the paper's Eq. (1)-(2) pose by pose, not the harness's FK.
    tip = fk_loop(case2.arm.link_lengths, traj.q_rad)
    np.testing.assert_allclose(traj.xy_cm, tip, atol=1e-9)
    # Every tip position lies on the planned polyline, to well under a millimetre.
    path = runs["bezier"].plan.path.xy
    d = point_segment_distance(tip[:, None, :], path[None, :-1], path[None, 1:]).min(axis=1)
    assert d.max() < 1e-3


def test_a_corner_is_passed_at_rest(case2, runs) -> None:
    plan = runs["nurbs"].plan  # T = [0 0 0 1 1 3 3 3]: a corner at P2 = (23, 23)
    t, q = time_parameterise(case2.arm, plan.check.q, plan.path.xy, dt=0.002)
    _, tip = forward_kinematics(case2.arm, q)
    at = int(np.argmin(np.hypot(*(tip - [23.0, 23.0]).T)))
    speed = np.abs(np.diff(q, axis=0)).max(axis=1) / (t[1] - t[0])
    assert speed[at - 1 : at + 1].min() < 0.05 * speed.max()


def test_save_and_load_round_trip(case2, runs, tmp_path) -> None:
    traj = runs["nurbs_uniform"].trajectory
    path = traj.save(tmp_path / "t.npz")
    back = load_trajectory(path)
    np.testing.assert_array_equal(back.q_rad, traj.q_rad)
    np.testing.assert_array_equal(back.time_s, traj.time_s)
    assert back.meta["planner"] == "nurbs_uniform"
    assert back.meta["scenario_sha256"] == case2.digest
    assert back.meta["units"]["q_rad"] == "rad"
    assert back.scenario_file == case2.source.resolve()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.npz"]


def _write(path, **arrays) -> None:
    np.savez(path, **arrays)


def _good(runs) -> dict:
    traj = runs["bezier"].trajectory
    return {
        "format": np.array("planar2r-trajectory"),
        "format_version": np.array(1),
        "time_s": traj.time_s,
        "q_rad": traj.q_rad,
        "xy_cm": traj.xy_cm,
        "meta_json": np.array(json.dumps({"planner": "bezier"})),
    }


@pytest.mark.parametrize(
    ("change", "field", "text"),
    [
        ({"format": np.array("something-else")}, "format", "not a planar2r trajectory"),
        ({"format_version": np.array(7)}, "format_version", "format version 7"),
        ({"meta_json": None}, "meta_json", "missing array"),
        ({"q_rad": "nan"}, "q_rad", "NaN"),
        ({"xy_cm": np.zeros((3, 2))}, "xy_cm", "must have shape"),
        ({"time_s": "reversed"}, "time_s", "increase"),
    ],
)
def test_bad_trajectory_files_are_refused(runs, tmp_path, change, field, text) -> None:
    arrays = _good(runs)
    for key, value in change.items():
        if value is None:
            del arrays[key]
        elif isinstance(value, str) and value == "nan":
            arrays[key] = arrays[key].copy()
            arrays[key][5, 1] = np.nan
        elif isinstance(value, str) and value == "reversed":
            arrays[key] = arrays[key][::-1].copy()
        else:
            arrays[key] = value
    path = tmp_path / "bad.npz"
    _write(path, **arrays)
    with pytest.raises(TrajectoryFileError, match=text) as err:
        load_trajectory(path)
    assert err.value.field == field
    assert str(path) in str(err.value)


def _refused_version(runs, tmp_path, version) -> TrajectoryFileError:
    arrays = _good(runs)
    arrays["format_version"] = version
    path = tmp_path / "bad.npz"
    _write(path, **arrays)
    with pytest.raises(TrajectoryFileError) as err:
        load_trajectory(path)
    assert str(path) in str(err.value)
    return err.value


@pytest.mark.parametrize(
    "version", [np.array([1]), np.array([[1]]), np.array([1, 1]), np.zeros((0,), dtype=int)]
)
def test_a_format_version_that_is_not_a_scalar_is_refused(runs, tmp_path, version) -> None:
    err = _refused_version(runs, tmp_path, version)
    assert err.field == "format_version"


@pytest.mark.parametrize(
    "version",
    [
        pytest.param(np.array(1.5), id="1.5"),
        pytest.param(np.array(1.0), id="1.0"),
        pytest.param(np.array(True), id="True"),
        pytest.param(np.array("1"), id="'1'"),
        pytest.param(np.array("one"), id="'one'"),
        pytest.param(np.array(1 + 0j), id="complex"),
        pytest.param(np.array(2), id="2"),
    ],
)
def test_a_format_version_that_is_not_the_integer_1_is_refused(runs, tmp_path, version) -> None:
    err = _refused_version(runs, tmp_path, version)
    assert err.field == "format_version"


def test_a_file_that_is_not_an_npz_is_refused(tmp_path) -> None:
    path = tmp_path / "x.npz"
    path.write_bytes(b"hello, not a zip")
    with pytest.raises(TrajectoryFileError, match=r"not a readable \.npz"):
        load_trajectory(path)
    with pytest.raises(TrajectoryFileError, match="no such file"):
        load_trajectory(tmp_path / "missing.npz")


def test_a_reference_path_along_the_shoulder_limit_is_timed_inside_the_limits() -> None:
    # Large-suite scene sparse_00019: the shortest path rides the shoulder's upper limit,
    # and the time law's spline once overshot it by 3.5e-7 rad, so the motion certificate
    # refused the reference's own trajectory.
    import tomllib
    from pathlib import Path

    from harness.bench.run import certify_trajectory
    from harness.core.scenario_file import parse_scenario
    from harness.core.timelaw import trajectory_from_path
    from harness.sweep.generator import generate_scenario
    from harness.sweep.suite import load_suite
    from planners import build_planner, check_path

    root = Path(__file__).resolve().parents[3]
    made = generate_scenario(
        load_suite(root / "suites" / "reference.toml"), "sparse", 19, reference=False
    )
    scenario = parse_scenario(tomllib.loads(made.toml), file="<sparse_00019>")
    path = build_planner(scenario, "shortest").solve(scenario, budget_s=30.0, seed=0).path
    check = check_path(scenario, "shortest", path)
    assert np.isclose(check.q[:, 0].max(), scenario.arm.shoulder_limits[1], atol=1e-6)
    trajectory = trajectory_from_path(scenario.arm, check.q, path.xy, {})
    assert scenario.arm.within_limits(trajectory.q_rad).all()
    assert certify_trajectory(scenario, "shortest", trajectory).min_clearance_cm > 0.0

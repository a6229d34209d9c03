"""The compiled checker equals the numpy path (collision.link_clearance, classify_points)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.core.checker import FastChecker, joint_clearance, joint_valid, tip_valid
from harness.core.collision import clearance, link_clearance
from harness.core.geometry import Circle, ConvexPolygon, Obstacle, Rectangle
from harness.core.kinematics import Arm, Elbow
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
ARM = Arm(
    link_lengths=(30.0, 20.0),
    link_radius=0.7,
    shoulder_limits=(0.0, math.pi),
    elbow_limits=(-2.4188584057763776, 2.4188584057763776),
)
SHAPES: dict[str, list[Obstacle]] = {
    "circle": [Circle((37.0, 15.0), 5.0), Circle((-11.0, 39.0), 3.0)],
    "rectangle": [Rectangle((-30.0, 36.0), (10.0, 5.0), 0.4), Rectangle((20.0, 20.0), (3.0, 8.0))],
    "polygon": [
        ConvexPolygon(((-36.0, 8.0), (-24.0, 8.0), (-22.0, 15.0), (-30.0, 21.0))),
        ConvexPolygon(((10.0, 30.0), (16.0, 31.0), (18.0, 36.0), (13.0, 40.0), (9.0, 35.0))),
    ],
}


def _random_poses(n: int, seed: int = 0) -> np.ndarray:
    # Wider than the limits, so that some poses break them.
    return np.random.default_rng(seed).uniform([-0.5, -3.0], [3.6, 3.0], (n, 2))


def _random_tips(n: int, seed: int = 1) -> np.ndarray:
    # Beyond the reach and into the inner zone, so that every PointClass appears.
    return np.random.default_rng(seed).uniform([-55.0, -5.0], [55.0, 55.0], (n, 2))


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_link_clearance_equals_numpy_for_every_shape(shape: str) -> None:
    obstacles = SHAPES[shape]
    q = _random_poses(20_000)
    fast1, fast2 = FastChecker.build(ARM, obstacles).link_clearance(q)
    ref1, ref2 = link_clearance(ARM, obstacles, q)
    np.testing.assert_allclose(fast1, ref1, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(fast2, ref2, rtol=0.0, atol=1e-12)
    # The sample reaches inside every obstacle, so the negative branch is compared too.
    assert (np.minimum(ref1, ref2) < 0.0).any(axis=0).all()


@pytest.mark.parametrize("margin", [0.0, 1.5])
@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_joint_validity_equals_numpy(shape: str, margin: float) -> None:
    obstacles = SHAPES[shape]
    checker = FastChecker.build(ARM, obstacles, min_clearance_cm=margin)
    q = _random_poses(20_000, seed=2)
    c = clearance(ARM, obstacles, q).min(axis=1)
    want = ARM.within_limits(q) & (c > margin)
    assert 0 < want.sum() < len(q)
    np.testing.assert_array_equal(checker.joint_valid(q), want)
    np.testing.assert_allclose(checker.joint_clearance(q), c, rtol=0.0, atol=1e-12)


def test_single_pose_kernels_equal_the_batch() -> None:
    checker = FastChecker.build(ARM, [o for group in SHAPES.values() for o in group])
    arm, table = checker.arm_row, checker.obstacle_table
    q = _random_poses(500, seed=3)
    xy = _random_tips(500, seed=4)
    assert [joint_valid(a, b, arm, table) for a, b in q] == checker.joint_valid(q).tolist()
    assert [tip_valid(x, y, arm, table) for x, y in xy] == checker.tip_valid(xy).tolist()
    np.testing.assert_array_equal(
        [joint_clearance(a, b, arm, table) for a, b in q], checker.joint_clearance(q)
    )


@pytest.mark.parametrize("scenario_name", ["case1", "shapes"])
def test_tip_classification_equals_classify_points(scenario_name: str) -> None:
    scenario = load_scenario(SCENARIOS / f"{scenario_name}.toml")
    checker = FastChecker.from_scenario(scenario)
    xy = _random_tips(50_000)
    ref = classify_points(scenario, xy)
    classes, q, min_clear = checker.classify_tips(xy)
    np.testing.assert_array_equal(classes, ref.classes)
    assert set(np.unique(classes)) == {int(c) for c in PointClass}
    np.testing.assert_allclose(q, ref.q, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(min_clear, ref.min_clearance, rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(checker.tip_valid(xy), ref.classes == PointClass.ACCEPTABLE)


def test_elbow_down_branch_equals_classify_points() -> None:
    scenario = load_scenario(SCENARIOS / "shapes.toml")
    arm = Arm(
        link_lengths=(30.0, 20.0),
        link_radius=0.5,
        shoulder_limits=(-math.pi, math.pi),
        elbow_limits=(-2.4, 2.4),
        elbow=Elbow.DOWN,
    )
    from dataclasses import replace

    scenario = replace(scenario, arm=arm)
    xy = _random_tips(20_000, seed=5)
    ref = classify_points(scenario, xy)
    classes, _, _ = FastChecker.from_scenario(scenario).classify_tips(xy)
    np.testing.assert_array_equal(classes, ref.classes)


def test_a_stretched_link_through_a_disc_is_invalid() -> None:
    # Independent of both paths: along x, link 1 passes through a disc at (15, 0).
    checker = FastChecker.build(Arm(), [Circle((15.0, 0.0), 2.0)])
    assert checker.joint_clearance(np.array([[0.0, 0.0]]))[0] == -2.0
    assert not checker.joint_valid(np.array([[0.0, 0.0]]))[0]
    assert checker.joint_valid(np.array([[math.pi / 2, 0.0]]))[0]


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="min_clearance_cm"):
        FastChecker.build(ARM, [], min_clearance_cm=-1.0)
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        FastChecker.build(ARM, []).joint_valid(np.zeros((3, 3)))

    class Blob:
        shape = "blob"

    with pytest.raises(TypeError, match="blob"):
        FastChecker.build(ARM, [Blob()])  # type: ignore[list-item]

"""Kinematics: FK of IK is the point, the branches, limits and reach errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.core.errors import ReachError
from harness.core.kinematics import Arm, elbow_down_ik, elbow_up_ik, forward_kinematics

ARM = Arm(link_lengths=(30.0, 20.0))


def _reachable_points(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    r = rng.uniform(10.001, 49.999, n)
    phi = rng.uniform(0.0, math.pi, n)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


@pytest.mark.parametrize("ik", [elbow_up_ik, elbow_down_ik])
def test_forward_of_inverse_returns_the_point(ik) -> None:
    xy = _reachable_points(2000)
    _, tip = forward_kinematics(ARM, ik(ARM, xy))
    np.testing.assert_allclose(tip, xy, atol=1e-9)


def test_elbow_up_has_negative_elbow_angle_and_elbow_above_the_line() -> None:
    xy = _reachable_points(500, seed=1)
    q = elbow_up_ik(ARM, xy)
    assert np.all(q[:, 1] <= 0.0)
    elbow, _ = forward_kinematics(ARM, q)
    # The elbow lies to the left of the base-to-tip line (counter-clockwise side).
    cross = xy[:, 0] * elbow[:, 1] - xy[:, 1] * elbow[:, 0]
    assert np.all(cross >= -1e-9)


def test_elbow_down_mirrors_elbow_up() -> None:
    xy = _reachable_points(200, seed=2)
    up, down = elbow_up_ik(ARM, xy), elbow_down_ik(ARM, xy)
    np.testing.assert_allclose(down[:, 1], -up[:, 1])


def test_forward_kinematics_matches_the_paper_equations_for_one_pose() -> None:
    elbow, tip = forward_kinematics(ARM, np.array([[math.pi / 2, -math.pi / 2]]))
    np.testing.assert_allclose(elbow[0], [0.0, 30.0], atol=1e-12)
    np.testing.assert_allclose(tip[0], [20.0, 30.0], atol=1e-12)


def test_out_of_reach_point_is_named_in_the_error() -> None:
    xy = np.array([[10.0, 10.0], [60.0, 1.0]])
    with pytest.raises(ReachError, match=r"point 1 \(60, 1\) cm is out of reach"):
        elbow_up_ik(ARM, xy)


def test_point_outside_joint_limits_is_an_error() -> None:
    arm = Arm(link_lengths=(30.0, 20.0), elbow_limits=(-2.0, 2.0))
    with pytest.raises(ReachError, match="outside the limits"):
        elbow_up_ik(arm, np.array([[12.0, 0.5]]))


def test_paper_elbow_limit_gives_a_twenty_cm_inner_zone() -> None:
    limit = math.acos(-0.75)
    arm = Arm(link_lengths=(30.0, 20.0), elbow_limits=(-limit, limit))
    assert arm.inner_radius == pytest.approx(10.0)
    assert arm.effective_inner_radius == pytest.approx(20.0)
    q = elbow_up_ik(arm, np.array([[20.5, 0.0], [19.5, 0.0]]), check=False)
    assert arm.within_limits(q).tolist() == [True, False]

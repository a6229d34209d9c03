"""The continuous certificate against brute-force dense sampling of the same joint motion."""

from __future__ import annotations

import numpy as np
import pytest

from harness.core.certificate import (
    certify_joint_path,
    link_displacement_bound,
    link_displacement_per_rad,
)
from harness.core.collision import clearance
from harness.core.geometry import Circle, ConvexPolygon, Rectangle
from harness.core.kinematics import Arm, forward_kinematics

ARM = Arm(link_lengths=(30.0, 20.0), link_radius=0.5)


def dense_min(arm: Arm, obstacles, q: np.ndarray, per_step: int = 2**11 + 1) -> float:
    """Brute force: the smallest clearance on a fine joint-linear resampling of q."""
    s = np.linspace(0.0, 1.0, per_step)[:, None, None]
    poses = (q[:-1][None] + s * np.diff(q, axis=0)[None]).reshape(-1, 2)
    return float(clearance(arm, obstacles, poses).min())


def test_displacement_bound_holds_for_every_point_of_both_links():
    rng = np.random.default_rng(0)
    qa = rng.uniform(-3, 3, (500, 2))
    dq = rng.uniform(-0.3, 0.3, (500, 2))
    d1, d2 = link_displacement_bound(ARM, dq)
    s = np.linspace(0, 1, 21)[:, None, None]
    e_a, t_a = forward_kinematics(ARM, qa)
    for frac in s[:, 0, 0]:
        e_b, t_b = forward_kinematics(ARM, qa + frac * dq)
        for r in np.linspace(0, 1, 11):
            p1a, p1b = r * e_a, r * e_b
            p2a, p2b = e_a + r * (t_a - e_a), e_b + r * (t_b - e_b)
            assert np.all(np.hypot(*(p1b - p1a).T) <= frac * d1 + 1e-9)
            assert np.all(np.hypot(*(p2b - p2a).T) <= frac * d2 + 1e-9)


def test_the_bound_per_radian_is_the_largest_displacement_of_a_unit_step():
    angle = np.linspace(0.0, 2.0 * np.pi, 200_001)
    unit = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    d1, d2 = link_displacement_bound(ARM, unit)
    per_rad = link_displacement_per_rad(ARM)
    assert np.all(np.maximum(d1, d2) <= per_rad + 1e-12)
    assert np.max(d2) == pytest.approx(per_rad, rel=1e-9)


def test_a_collision_between_two_clear_samples_is_found():
    # Two poses either side of a small disc: both clear, the sweep between them is not.
    disc = Circle((0.0, 50.0 - 5.0), 1.0)
    q = np.array([[np.pi / 2 - 0.2, 0.0], [np.pi / 2 + 0.2, 0.0]])
    assert clearance(ARM, [disc], q).min() > 0.0
    assert dense_min(ARM, [disc], q) < 0.0
    cert = certify_joint_path(ARM, [disc], q)
    assert not cert.ok
    assert cert.first_bad_segment == 0
    assert cert.min_sample_clearance_cm < 0.0


@pytest.mark.parametrize("seed", range(6))
def test_certified_bound_is_below_the_dense_minimum_and_close_to_it(seed):
    rng = np.random.default_rng(seed)
    obstacles = [
        Circle((rng.uniform(-40, 40), rng.uniform(5, 45)), rng.uniform(1, 5)),
        Rectangle((rng.uniform(-40, 40), rng.uniform(5, 45)), (4.0, 2.0), rng.uniform(0, 3)),
        ConvexPolygon(((10.0, 40.0), (14.0, 41.0), (12.0, 45.0))),
    ]
    q = np.cumsum(rng.uniform(-0.15, 0.15, (40, 2)), axis=0) + np.array([1.5, -1.0])
    cert = certify_joint_path(ARM, obstacles, q, margin_cm=-100.0)
    truth = dense_min(ARM, obstacles, q)
    assert cert.min_clearance_cm <= truth + 1e-9
    # The certificate's poses are real poses of the motion: none is below the true minimum,
    # which the dense grid (dyadic fractions, as the halvings) approaches from above.
    assert cert.min_sample_clearance_cm - cert.min_clearance_cm <= 1e-3 + 1e-9
    assert truth - cert.min_clearance_cm <= 2e-3


@pytest.mark.parametrize("seed", range(20))
def test_ok_means_the_dense_motion_keeps_the_margin(seed):
    rng = np.random.default_rng(100 + seed)
    obstacles = [Circle((rng.uniform(-30, 30), rng.uniform(10, 45)), rng.uniform(1, 6))]
    q = np.cumsum(rng.uniform(-0.2, 0.2, (15, 2)), axis=0) + np.array([1.5, -1.0])
    margin = float(rng.uniform(0.0, 2.0))
    cert = certify_joint_path(ARM, obstacles, q, margin_cm=margin)
    truth = dense_min(ARM, obstacles, q)
    if cert.ok:
        assert truth >= margin - 1e-9
    # Conservative the other way too: a motion that really breaks the margin is never ok.
    if truth < margin - 1e-6:
        assert not cert.ok


def test_a_pose_outside_the_joint_limits_is_refused():
    arm = Arm(shoulder_limits=(0.0, np.pi), elbow_limits=(-2.0, 2.0))
    cert = certify_joint_path(arm, [], np.array([[0.5, 0.0], [0.5, 2.5]]))
    assert not cert.ok
    assert "joint limits" in cert.reason


def test_no_obstacles_is_clear_everywhere():
    cert = certify_joint_path(ARM, [], np.array([[0.5, -0.5], [1.0, -1.0]]))
    assert cert.ok and cert.min_clearance_cm == np.inf


@pytest.mark.parametrize(("height", "margin", "ok"), [
    (5.0, 2.5, True),  # clearance exactly the margin: free
    (5.0, 0.0, True),
    (2.5, 0.0, False),  # touching (clearance exactly 0): a collision, even at margin 0
])  # fmt: skip
def test_the_certificate_follows_the_margin_rule_at_the_boundary(height, margin, ok):
    # Stretched along x, link 1 passes under a disc of radius 2 at (15, height): the
    # capsule of radius 0.5 clears it by exactly height - 2.5 cm at the pose and the least
    # over a small symmetric swing of the elbow.
    disc = Circle((15.0, height), 2.0)
    q = np.array([[0.0, -0.1], [0.0, 0.0], [0.0, 0.1]])
    assert clearance(ARM, [disc], q[1:2]).min() == height - 2.5
    cert = certify_joint_path(ARM, [disc], q, margin_cm=margin)
    assert cert.ok is ok
    assert cert.min_sample_clearance_cm == height - 2.5

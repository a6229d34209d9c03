"""Link clearance: the vectorised routine equals a plain loop over poses and obstacles."""

from __future__ import annotations

import math

import numpy as np

from harness.core.collision import clearance, link_clearance
from harness.core.geometry import Circle, Rectangle
from harness.core.kinematics import Arm


def _dist(p, a, b) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    t = ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)
    t = min(max(t, 0.0), 1.0)
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def test_vectorised_clearance_equals_plain_loop_for_discs() -> None:
    arm = Arm(link_lengths=(30.0, 20.0), link_radius=0.8)
    obstacles = [Circle((37.0, 15.0), 5.0), Circle((-11.0, 39.0), 5.0), Circle((15.0, 36.0), 3.0)]
    rng = np.random.default_rng(0)
    q = rng.uniform(-math.pi, math.pi, (300, 2))
    link1, link2 = link_clearance(arm, obstacles, q)
    for i, (t1, t2) in enumerate(q):
        elbow = (30.0 * math.cos(t1), 30.0 * math.sin(t1))
        tip = (elbow[0] + 20.0 * math.cos(t1 + t2), elbow[1] + 20.0 * math.sin(t1 + t2))
        for j, ob in enumerate(obstacles):
            want1 = _dist(ob.center, (0.0, 0.0), elbow) - ob.radius - 0.8
            want2 = _dist(ob.center, elbow, tip) - ob.radius - 0.8
            assert math.isclose(link1[i, j], want1, abs_tol=1e-9)
            assert math.isclose(link2[i, j], want2, abs_tol=1e-9)
    np.testing.assert_array_equal(clearance(arm, obstacles, q), np.minimum(link1, link2))


def test_clearance_shape_is_poses_by_obstacles() -> None:
    arm = Arm()
    obstacles = [Circle((20.0, 20.0), 2.0), Rectangle((-20.0, 20.0), (4.0, 6.0), 0.3)]
    q = np.zeros((7, 2))
    assert clearance(arm, obstacles, q).shape == (7, 2)


def test_a_link_through_an_obstacle_has_negative_clearance() -> None:
    arm = Arm()
    # Stretched along x, link 1 passes through a disc at (15, 0).
    c = clearance(arm, [Circle((15.0, 0.0), 2.0)], np.array([[0.0, 0.0]]))
    assert c[0, 0] == -2.0

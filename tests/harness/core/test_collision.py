"""Link clearance: the vectorised routine equals a plain loop over poses and obstacles; the
margin rule is the documented one."""

from __future__ import annotations

import math

import numpy as np

from harness.core.collision import clearance, keeps_margin, link_clearance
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


# (clearance, margin, free): touching is a collision at any margin, exactly the margin is free.
_RULE = [
    (0.0, 0.0, False),
    (1e-300, 0.0, True),
    (-1e-300, 0.0, False),
    (2.5, 2.5, True),
    (math.nextafter(2.5, 0.0), 2.5, False),
    (0.0, 2.5, False),
    (3.0, 2.5, True),
    (math.inf, 2.5, True),
    (math.nan, 0.0, False),
]


def test_the_margin_rule_is_positive_and_at_least_the_margin() -> None:
    for c, margin, free in _RULE:
        assert keeps_margin(c, margin) is free, (c, margin)
    # The same verdicts element by element on arrays, with one margin per call.
    for margin in {m for _, m, _ in _RULE}:
        rows = [(c, f) for c, m, f in _RULE if m == margin]
        got = keeps_margin(np.array([c for c, _ in rows]), margin)
        assert got.dtype == np.bool_
        assert got.tolist() == [f for _, f in rows]

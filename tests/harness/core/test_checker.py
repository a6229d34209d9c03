"""The compiled checker equals the numpy path (collision.link_clearance, classify_points), and
both apply the documented margin rule, the boundary case (clearance exactly the margin) too."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.core.certificate import certify_joint_path
from harness.core.checker import FastChecker, joint_clearance, joint_valid, tip_free, tip_valid
from harness.core.collision import clearance, keeps_margin, link_clearance
from harness.core.geometry import Circle, ConvexPolygon, Obstacle, Rectangle
from harness.core.kinematics import Arm, Elbow
from harness.core.scenario import Scenario, WorkspaceBounds
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, classify_points
from tests.harness.core.margin_edge import (
    EDGE_ARM,
    EDGE_OBSTACLES,
    EDGE_POSE,
    EDGE_TIP,
    edge_scenario,
)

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
    checker = FastChecker.build(
        ARM, [o for group in SHAPES.values() for o in group], workspace=WorkspaceBounds()
    )
    arm, table = checker.arm_row, checker.obstacle_table
    q = _random_poses(500, seed=3)
    xy = _random_tips(500, seed=4)
    assert [joint_valid(a, b, arm, table) for a, b in q] == checker.joint_valid(q).tolist()
    assert [tip_valid(x, y, arm, table) for x, y in xy] == checker.tip_valid(xy).tolist()
    assert [tip_free(x, y, arm, table) for x, y in xy] == checker.tip_free(xy).tolist()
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


def _free_tips(scenario: Scenario, xy: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The documented rule by numpy: tip in the workspace rectangle, acceptable to
    classify_points, clearance > 0 and >= margin; and the clearance, shape (N,) [cm]."""
    found = classify_points(scenario, xy)
    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
    c = found.min_clearance
    with np.errstate(invalid="ignore"):
        rule = (c > 0.0) & (c >= margin)
    return inside & (found.classes == PointClass.ACCEPTABLE) & rule, c


@pytest.mark.parametrize("margin", [0.0, 0.7])
@pytest.mark.parametrize("scenario_name", ["case1", "case2", "shapes"])
def test_tip_free_equals_the_numpy_rule(scenario_name: str, margin: float) -> None:
    scenario = load_scenario(SCENARIOS / f"{scenario_name}.toml")
    checker = FastChecker.from_scenario(scenario, min_clearance_cm=margin)
    xy = np.random.default_rng(6).uniform([-52.0, -2.0], [52.0, 52.0], (40_000, 2))
    want, c = _free_tips(scenario, xy, margin)
    # Points within 1e-9 cm of a threshold may round either way; none is that close here.
    assert np.nanmin(np.minimum(np.abs(c - margin), np.abs(c))) > 1e-9
    got = checker.tip_free(xy)
    np.testing.assert_array_equal(got, want)
    assert 0 < got.sum() < len(xy)
    # Below the rectangle but in reach: acceptable to classify_points, yet not free.
    below = checker.tip_valid(xy) & (xy[:, 1] < scenario.workspace.y_range[0])
    assert below.any() and not got[below].any()


def _dense_samples(a: np.ndarray, b: np.ndarray, step: float) -> list[np.ndarray]:
    """Each segment's samples: ceil(L / step) + 1 evenly spaced points, ends included."""
    out = []
    for p, r in zip(a, b, strict=True):
        n = max(math.ceil(math.hypot(*(r - p)) / step), 1)
        out.append(p + (np.arange(n + 1) / n)[:, None] * (r - p))
    return out


@pytest.mark.parametrize("scenario_name", ["case1", "shapes"])
def test_segments_free_equals_every_sample_free_by_numpy(scenario_name: str) -> None:
    scenario = load_scenario(SCENARIOS / f"{scenario_name}.toml")
    checker = FastChecker.from_scenario(scenario, min_clearance_cm=0.2)
    rng = np.random.default_rng(7)
    a = rng.uniform([-50.0, 0.0], [50.0, 50.0], (300, 2))
    b = a + rng.normal(scale=4.0, size=a.shape)
    step = 0.05
    ok, tested = checker.segments_free(a, b, step)
    per_segment = [_free_tips(scenario, pts, 0.2)[0] for pts in _dense_samples(a, b, step)]
    assert ok.tolist() == [bool(f.all()) for f in per_segment]
    assert 0 < ok.sum() < len(a)
    # Each segment stops at its first blocked sample.
    assert tested == sum(len(f) if f.all() else int(np.argmin(f)) + 1 for f in per_segment)


@pytest.mark.parametrize("scenario_name", ["case1", "shapes"])
def test_bisect_equals_a_numpy_bisection(scenario_name: str) -> None:
    scenario = load_scenario(SCENARIOS / f"{scenario_name}.toml")
    checker = FastChecker.from_scenario(scenario, min_clearance_cm=0.2)
    xy = np.random.default_rng(8).uniform([-50.0, 0.0], [50.0, 50.0], (400, 2))
    free = _free_tips(scenario, xy, 0.2)[0]
    k = min(40, int(free.sum()), int((~free).sum()))
    base, d = xy[~free][:k], xy[free][:k] - xy[~free][:k]
    lo, hi = np.zeros(k), np.ones(k)
    got = checker.bisect(base, d, lo, hi, 20)
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        ok = _free_tips(scenario, base + mid[:, None] * d, 0.2)[0]
        lo, hi = np.where(ok, lo, mid), np.where(ok, mid, hi)
    np.testing.assert_array_equal(got, hi)
    assert _free_tips(scenario, base + got[:, None] * d, 0.2)[0].all()


@pytest.mark.parametrize("margin", [0.0, 2.5, math.nextafter(2.5, math.inf)])
@pytest.mark.parametrize("case", sorted(EDGE_OBSTACLES))
def test_the_boundary_case_follows_the_documented_rule_in_numpy_and_compiled(
    case: str, margin: float
) -> None:
    obstacle, expected_clearance = EDGE_OBSTACLES[case]
    q, tip = np.array([EDGE_POSE]), np.array([EDGE_TIP])
    c = float(clearance(EDGE_ARM, [obstacle], q).min())
    assert c == expected_clearance
    # The documented rule: touching is a collision, exactly the margin is free.
    free = c > 0.0 and c >= margin
    assert free == (expected_clearance == 2.5 and margin <= 2.5)
    # numpy: the rule itself, the classifier (margin 0) and the motion certificate.
    assert bool(keeps_margin(c, margin)) is free
    assert bool(keeps_margin(np.array([c]), margin)[0]) is free
    cert = certify_joint_path(EDGE_ARM, [obstacle], q, margin_cm=margin)
    assert cert.ok is free
    if margin == 0.0:
        found = classify_points(edge_scenario(obstacle), tip)
        assert bool(found.classes[0] == PointClass.ACCEPTABLE) is free
    # Compiled: the same clearance to the last bit, and the same verdict from every test.
    checker = FastChecker.build(
        EDGE_ARM, [obstacle], min_clearance_cm=margin, workspace=WorkspaceBounds()
    )
    arm, table = checker.arm_row, checker.obstacle_table
    assert checker.joint_clearance(q)[0] == c
    classes, _, tip_clearance = checker.classify_tips(tip)
    assert tip_clearance[0] == c
    assert bool(classes[0] == PointClass.ACCEPTABLE) is free
    assert bool(checker.joint_valid(q)[0]) is free
    assert bool(checker.tip_valid(tip)[0]) is free
    assert bool(checker.tip_free(tip)[0]) is free
    assert joint_valid(*EDGE_POSE, arm, table) is free
    assert tip_valid(*EDGE_TIP, arm, table) is free
    assert tip_free(*EDGE_TIP, arm, table) is free

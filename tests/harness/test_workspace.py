"""Workspace analysis: classification against a plain loop, grid size, saved maps."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from harness.scenario import Scenario
from harness.workspace import PointClass, analyse_workspace, classify_points
from tests.oracles import classify_loop


@pytest.mark.parametrize("radius", [0.0, 1.0])
def test_classification_equals_a_plain_loop(case1: Scenario, radius: float) -> None:
    arm = dataclasses.replace(case1.arm, link_radius=radius)
    scenario = dataclasses.replace(case1, arm=arm)
    wsmap = analyse_workspace(scenario, resolution=2.5)
    for iy, y in enumerate(wsmap.y):
        for ix, x in enumerate(wsmap.x):
            cls, ob = classify_loop(scenario, float(x), float(y))
            assert wsmap.classes[iy, ix] == cls, (x, y)
            if cls in (PointClass.COLLISION, PointClass.ACCEPTABLE):
                assert wsmap.obstacle[iy, ix] == ob, (x, y)


def test_every_class_appears_in_the_paper_case(case1: Scenario) -> None:
    counts = analyse_workspace(case1).counts()
    assert all(n > 0 for n in counts.values()), counts


def test_one_millimetre_grid_has_half_a_million_points(case2: Scenario) -> None:
    wsmap = analyse_workspace(case2, resolution=0.1)
    assert wsmap.classes.shape == (501, 1001)
    assert wsmap.x[0] == -50.0 and wsmap.x[-1] == pytest.approx(50.0)


def test_points_inside_an_obstacle_are_collisions(case2: Scenario) -> None:
    centres = np.array([ob.center for ob in case2.obstacles])
    found = classify_points(case2, centres)
    assert np.all(found.classes == PointClass.COLLISION)
    assert found.obstacle.tolist() == [0, 1, 2, 3]


def test_map_saves_to_npz_with_metadata(case2: Scenario, tmp_path) -> None:
    wsmap = analyse_workspace(case2, resolution=5.0)
    path = wsmap.save(tmp_path / "ws.npz")
    with np.load(path) as npz:
        np.testing.assert_array_equal(npz["classes"], wsmap.classes)
        assert "planar2r-workspace" in str(npz["meta_json"])
    assert [p.name for p in tmp_path.iterdir()] == ["ws.npz"]


def test_bad_resolution_is_refused(case2: Scenario) -> None:
    with pytest.raises(ValueError, match="resolution"):
        analyse_workspace(case2, resolution=0.0)

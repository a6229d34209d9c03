"""Workspace analysis: classification against a plain loop, grid size, saved maps."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from harness.core import workspace
from harness.core.errors import HarnessError
from harness.core.scenario import Scenario
from harness.core.workspace import PointClass, analyse_workspace, classify_points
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
    with np.load(path, allow_pickle=False) as npz:
        assert sorted(npz.files) == ["classes", "meta_json", "obstacle", "x_cm", "y_cm"]
        np.testing.assert_array_equal(npz["classes"], wsmap.classes)
        np.testing.assert_array_equal(npz["obstacle"], wsmap.obstacle)
        np.testing.assert_array_equal(npz["x_cm"], wsmap.x)
        np.testing.assert_array_equal(npz["y_cm"], wsmap.y)
        assert npz["classes"].dtype == np.uint8 and npz["obstacle"].dtype == np.int16
        meta = json.loads(str(npz["meta_json"]))
    assert meta["format"] == "planar2r-workspace" and meta["format_version"] == 1
    assert meta["scenario"] == "case2" and meta["resolution_cm"] == 5.0
    assert meta["classes"] == {c.name.lower(): int(c) for c in PointClass}
    assert [p.name for p in tmp_path.iterdir()] == ["ws.npz"]
    # The same map gives the same bytes: a re-run leaves a committed map unchanged.
    assert wsmap.save(tmp_path / "again.npz").read_bytes() == path.read_bytes()


def test_a_saved_map_reads_back_equal(case2: Scenario, tmp_path) -> None:
    wsmap = analyse_workspace(case2, resolution=5.0)
    back = workspace.load_workspace(wsmap.save(tmp_path / "ws.npz"))
    assert back.scenario == wsmap.scenario and back.resolution_cm == wsmap.resolution_cm
    for name in ("x", "y", "classes", "obstacle"):
        np.testing.assert_array_equal(getattr(back, name), getattr(wsmap, name))


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"meta_json": np.array("{not json")}, "meta_json"),
        ({"classes": np.full((2, 2), 9, dtype=np.uint8)}, "classes"),
        ({"x_cm": np.array([np.nan, 1.0])}, "x_cm"),
    ],
)
def test_a_bad_map_file_is_refused_naming_the_file_and_field(
    case2: Scenario, tmp_path, change, field
) -> None:
    path = analyse_workspace(case2, resolution=5.0).save(tmp_path / "ws.npz")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays.update(change)
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(HarnessError) as err:
        workspace.load_workspace(bad)
    assert str(bad) in str(err.value) and field in str(err.value)


def test_bad_resolution_is_refused(case2: Scenario) -> None:
    with pytest.raises(ValueError, match="resolution"):
        analyse_workspace(case2, resolution=0.0)

"""A new obstacle shape is one class and one registry line: nothing downstream changes.

The shape here, an equilateral triangle given by its centre, circumradius and rotation, is
registered only in ``OBSTACLE_SHAPES``. A scenario that names it loads; the numpy geometry,
the compiled checker, MuJoCo's model and the drawing all see it as the polygon it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
import pytest

from harness.core import scenario_file
from harness.core.checker import FastChecker
from harness.core.collision import link_clearance
from harness.core.fields import Fields
from harness.core.geometry import ConvexPolygon
from harness.core.scenario_file import load_scenario
from tests.conftest import SCENARIOS


@dataclass(frozen=True)
class Triangle:
    center: tuple[float, float]
    radius: float
    angle: float = 0.0
    shape: ClassVar[str] = "triangle"

    @classmethod
    def from_fields(cls, f: Fields) -> Triangle:
        return cls(f.pair("center"), f.number("radius", positive=True), f.number("angle", 0.0))

    @cached_property
    def primitive(self) -> ConvexPolygon:
        turns = self.angle + np.arange(3) * 2.0 * math.pi / 3.0
        return ConvexPolygon(
            tuple(
                (
                    self.center[0] + self.radius * math.cos(a),
                    self.center[1] + self.radius * math.sin(a),
                )
                for a in turns
            )
        )

    def segment_clearance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return self.primitive.segment_clearance(a, b)

    def contains(self, points: np.ndarray) -> np.ndarray:
        return self.primitive.contains(points)


@pytest.fixture
def triangle_scene(tmp_path, monkeypatch):
    monkeypatch.setitem(scenario_file.OBSTACLE_SHAPES, "triangle", Triangle)
    text = (SCENARIOS / "shapes.toml").read_text(encoding="utf-8")
    text += (
        '\n[[obstacles]]\nshape = "triangle"\ncenter = [-38.0, 12.0]\nradius = 3.0\nangle = 0.3\n'
    )
    path = tmp_path / "triangle.toml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def test_a_registered_shape_loads_and_an_unknown_one_is_refused(triangle_scene, tmp_path) -> None:
    assert isinstance(triangle_scene.obstacles[-1], Triangle)
    bad = tmp_path / "bad.toml"
    bad.write_text(
        (SCENARIOS / "shapes.toml").read_text(encoding="utf-8")
        + '\n[[obstacles]]\nshape = "ellipse"\ncenter = [0.0, 42.0]\n',
        encoding="utf-8",
    )
    assert "ellipse" not in scenario_file.OBSTACLE_SHAPES
    with pytest.raises(Exception, match=r"obstacles\[\d+\]\.shape: unknown obstacle shape"):
        load_scenario(bad)


def test_the_compiled_checker_sees_the_new_shape_as_numpy_does(triangle_scene) -> None:
    rng = np.random.default_rng(7)
    q = np.column_stack([rng.uniform(0.0, math.pi, 4000), rng.uniform(-2.4, 2.4, 4000)])
    fast = FastChecker.from_scenario(triangle_scene).link_clearance(q)
    slow = link_clearance(triangle_scene.arm, triangle_scene.obstacles, q)
    for c_fast, c_slow in zip(fast, slow, strict=True):
        np.testing.assert_allclose(c_fast, c_slow, atol=1e-9)
    # Some poses must touch the triangle for the comparison to mean anything.
    assert (slow[1][:, -1] < 0.0).any() or (slow[0][:, -1] < 0.0).any()


def test_mujoco_and_the_drawing_take_the_new_shape(triangle_scene) -> None:
    from matplotlib.figure import Figure

    from harness.sim.draw import draw_obstacles
    from harness.sim.model import build_model

    model = build_model(triangle_scene)
    names = [model.model.geom(i).name for i in range(model.model.ngeom)]
    assert sum(n.startswith("obstacle") for n in names) == len(triangle_scene.obstacles)
    ax = Figure().subplots()
    draw_obstacles(ax, triangle_scene.obstacles)
    assert len(ax.patches) == len(triangle_scene.obstacles)

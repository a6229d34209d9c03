"""Drawing that the figures, the sweep report and the firmware twin share.

Obstacles on an axes, the colour of each point class, and saving a figure as a PNG.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon as PolygonPatch

from harness.core.atomic import write_atomic
from harness.core.geometry import Circle, Obstacle
from harness.core.workspace import PointClass

__all__ = [
    "CLASS_COLOURS",
    "draw_obstacles",
    "save_figure",
]


CLASS_COLOURS = {
    PointClass.ACCEPTABLE: "#ffffff",
    PointClass.OUT_OF_REACH: "#d9d9d9",
    PointClass.INNER_ZONE: "#9e9e9e",
    PointClass.JOINT_LIMITS: "#c6dbef",
    PointClass.COLLISION: "#fcae91",
}


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG to ``path`` through a temporary file and a rename, then close it.

    A figure drawn through pyplot is closed there; one made with the object API (as
    :mod:`harness.bench.figures` makes them) is not known to pyplot, which is then not loaded.
    """
    try:
        return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        pyplot = sys.modules.get("matplotlib.pyplot")
        if pyplot is not None:
            pyplot.close(fig)


def draw_obstacles(ax: Axes, obstacles: Sequence[Obstacle]) -> None:
    """Draw each obstacle (its disc or polygon) in grey on ``ax``, numbered from 1 [cm]."""
    for i, ob in enumerate(obstacles):
        style = {"facecolor": "#7f7f7f", "edgecolor": "black", "alpha": 0.8, "zorder": 3}
        poly = ob.primitive
        if isinstance(poly, Circle):
            ax.add_patch(CirclePatch(poly.center, poly.radius, **style))
            centre = poly.center
        else:
            ax.add_patch(PolygonPatch(np.asarray(poly.vertices), closed=True, **style))
            centre = tuple(np.mean(poly.vertices, axis=0))
        ax.annotate(str(i + 1), centre, ha="center", va="center", color="white", zorder=4)

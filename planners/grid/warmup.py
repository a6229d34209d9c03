"""The grid planners' share of the warm-up: their free-space kernels, called as they call them.

:func:`planners.warmup.warm_kernels` runs :func:`warm_grid` for the ``"grid"`` group.
"""

from __future__ import annotations

import numpy as np

from harness.core.scenario import Scenario
from planners.grid._freespace import FreeSpace
from planners.grid._taut import _upper_hull

__all__ = ["warm_grid"]


def warm_grid(scene: Scenario) -> None:
    """Compile (or load) every kernel ``FreeSpace`` and the taut refinement call, on ``scene``.

    Through FreeSpace, as the planners call the checker: the same dtypes and layouts. The
    scene should hold one obstacle of each primitive so that every branch compiles.
    """
    space = FreeSpace(scene, margin_cm=0.0)
    a = np.array([[40.0, 10.0]])
    b = np.array([[10.0, 40.0]])
    space.free(np.concatenate([a, b]))
    space.segments_free(a, b, 1.0)
    space.bisect(a, np.array([[0.0, 1.0]]), np.zeros(1), np.ones(1), 2)
    _upper_hull(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0]))

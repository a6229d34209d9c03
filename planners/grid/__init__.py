"""Grid planners on the workspace map and the joint grid, and the exact shortest tip path.

The reference, ``shortest`` (:class:`ShortestPlanner`, :func:`shortest_path` and its default
safety gap), is named here and imported when first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planners.registry import lazy_exports

if TYPE_CHECKING:
    from planners.grid.shortest import DEFAULT_SAFETY_CM, ShortestPlanner, shortest_path

__all__ = ["DEFAULT_SAFETY_CM", "ShortestPlanner", "shortest_path"]

__getattr__ = lazy_exports(__name__, dict.fromkeys(__all__, "planners.grid.shortest"))

"""Sampling planners: OMPL's RRT-Connect, RRT*, Informed RRT*, BIT* and PRM* on our checker.

:class:`OmplPlanner` is named here and imported (with OMPL) when first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planners.registry import lazy_exports

if TYPE_CHECKING:
    from planners.sampling.ompl_planner import OmplPlanner

__all__ = ["OmplPlanner"]

__getattr__ = lazy_exports(__name__, {"OmplPlanner": "planners.sampling.ompl_planner"})

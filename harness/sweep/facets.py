"""A sweep's planners as its rows name them: who they are, their families and colours, and the
grid of panels (one per family) that the report's faceted figures draw on."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from harness.bench.colours import PlannerIdentity, by_family, planner_colours
from planners import family_label

__all__ = ["FacetPanel", "family_panels", "row_colours", "row_planners"]

#: Panels a row, and each panel's size [inch].
COLUMNS = 4
PANEL_SIZE_IN = (3.5, 2.8)

#: One panel of a faceted figure: its axes and its family's planners, in members' order.
FacetPanel = tuple[Axes, list[PlannerIdentity]]


def row_planners(rows: Sequence[Mapping[str, Any]]) -> list[PlannerIdentity]:
    """Each planner of the rows once, in the order they first appear, with the kind and the
    options of its first row (``planner_kind``, ``planner_options`` as JSON); a row without
    them counts as a planner of the kind its name says."""
    out: dict[str, PlannerIdentity] = {}
    for r in rows:
        name = str(r["planner"])
        if name in out:
            continue
        try:
            options = json.loads(str(r.get("planner_options") or "{}"))
        except json.JSONDecodeError:
            options = {}
        kind = str(r.get("planner_kind") or options.get("kind") or name)
        out[name] = PlannerIdentity(name, kind, options if isinstance(options, dict) else {})
    return list(out.values())


def row_colours(rows: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """Each planner's colour ("#rrggbb", :func:`harness.bench.colours.planner_colours`): the
    same in every figure and page of a report of these rows, no two alike."""
    return planner_colours(row_planners(rows))


def family_panels(
    rows: Sequence[Mapping[str, Any]], title: str, *, sharey: bool = True
) -> tuple[Figure, dict[str, FacetPanel]]:
    """A figure of one panel per planner family of the rows, in display order, titled by
    family; x shared, y too unless ``sharey`` is false; panels left over are hidden.

    Returns:
        The figure (through pyplot, which :func:`harness.sim.draw.save_figure` closes) and,
        per family key, its panel.
    """
    groups = by_family(row_planners(rows))
    n = max(len(groups), 1)
    cols = min(COLUMNS, n)
    nrows = math.ceil(n / cols)
    w, h = PANEL_SIZE_IN
    fig, axes = plt.subplots(
        nrows, cols, figsize=(w * cols + 0.4, h * nrows + 0.7), sharex=True, sharey=sharey,
        squeeze=False,
    )  # fmt: skip
    flat = list(axes.ravel())
    panels: dict[str, FacetPanel] = {}
    for ax, (family, members) in zip(flat, groups.items(), strict=False):
        ax.set_title(family_label(family), fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=7, labelbottom=True)
        panels[family] = (ax, members)
    for ax in flat[len(groups) :]:
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    return fig, panels

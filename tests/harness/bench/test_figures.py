"""The planner table's figure: a panel per planner family, its paths in their colours."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_hex

from harness.bench.colours import PlannerIdentity, by_family, planner_colours
from harness.bench.figures import planners_figure
from harness.core.scenario_file import load_scenario
from harness.core.workspace import analyse_workspace
from planners import family_label
from tests.conftest import ROOT


def _case1() -> list[PlannerIdentity]:
    sc = load_scenario(ROOT / "scenarios" / "case1.toml")
    return [PlannerIdentity(n, s.kind, s.table) for n, s in sc.planners.items()]


def test_the_planner_figure_has_a_panel_per_family_with_exactly_its_paths() -> None:
    sc = load_scenario(ROOT / "scenarios" / "case1.toml")
    line = np.linspace(sc.start, sc.goal, 20)
    # A made-up path per planner, each its own height off the straight line [cm].
    paths = {name: line + np.array([0.0, 0.1 * k]) for k, name in enumerate(sc.planners)}
    fig = planners_figure(sc, analyse_workspace(sc, resolution=1.0), paths, 60.0, "shortest")
    colours = planner_colours(_case1())
    groups = by_family(_case1())
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title() for ax in panels] == [family_label(f) for f in groups]
    for ax, members in zip(panels, groups.values(), strict=True):
        drawn = [line for line in ax.get_lines() if len(line.get_xdata()) > 1]
        *own, ref = drawn
        assert [line.get_label().split(":")[0] for line in own] == [p.name for p in members]
        assert [to_hex(line.get_color()) for line in own] == [colours[p.name] for p in members]
        for line, p in zip(own, members, strict=True):
            np.testing.assert_array_equal(line.get_xydata(), paths[p.name])
            gap = 100 * (np.hypot(*np.diff(paths[p.name], axis=0).T).sum() - 60.0) / 60.0
            assert f"({gap:+.2f}%)" in line.get_label()
        # The reference, thin, dashed and black in every panel.
        assert ref.get_linestyle() == "--" and to_hex(ref.get_color()) == "#000000"
        np.testing.assert_array_equal(ref.get_xydata(), paths["shortest"])
        assert len(ax.get_legend().get_texts()) == len(members) + 1
    assert all(panels[0].get_shared_x_axes().joined(panels[0], ax) for ax in panels)
    assert all(panels[0].get_shared_y_axes().joined(panels[0], ax) for ax in panels)

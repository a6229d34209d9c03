"""Planner colours: fixed by name, kind and options; hue by family; never shared in a set."""

from __future__ import annotations

import colorsys

from matplotlib.colors import to_rgb

from harness.bench.colours import (
    FAMILY_COLOURS,
    FAMILY_SHADES,
    PlannerIdentity,
    by_family,
    planner_colour,
    planner_colours,
)
from harness.core.scenario_file import load_scenario
from harness.sweep.suite import load_suite
from planners import FAMILIES, FAMILY_KEYS
from tests.conftest import ROOT


def _case1() -> list[PlannerIdentity]:
    sc = load_scenario(ROOT / "scenarios" / "case1.toml")
    return [PlannerIdentity(n, s.kind, s.table) for n, s in sc.planners.items()]


def _default() -> list[PlannerIdentity]:
    suite = load_suite(ROOT / "suites" / "default.toml")
    return [PlannerIdentity(n, str(t["kind"]), t) for n, t in suite.planners.items()]


def _hue(colour: str) -> float:
    return colorsys.rgb_to_hls(*to_rgb(colour))[0]


def test_every_family_has_a_shade_per_member_and_no_two_shades_anywhere_agree() -> None:
    assert set(FAMILY_COLOURS) == set(FAMILY_SHADES) == set(FAMILY_KEYS)
    for f in FAMILIES:
        assert len(FAMILY_SHADES[f.key]) == len(f.members), f.key
    shades = [c for f in FAMILY_KEYS for c in FAMILY_SHADES[f]]
    assert len({c.lower() for c in shades}) == len(shades)


def test_no_two_planners_of_case1_or_the_default_suite_share_a_colour() -> None:
    for planners in (_case1(), _default()):
        colours = planner_colours(planners)
        assert len(colours) == len(planners) in (29, 12)
        assert len(set(colours.values())) == len(colours)


def test_a_planners_colour_does_not_depend_on_the_others_or_their_order() -> None:
    case1, default = planner_colours(_case1()), planner_colours(_default())
    alone = {p.name: planner_colour(p.name, p.kind, p.options) for p in _case1()}
    assert case1 == alone
    assert planner_colours(reversed(_case1())) == case1
    for name in set(case1) & set(default):
        assert case1[name] == default[name], name
    assert len(set(case1) & set(default)) == 11  # all but the line


def test_a_family_is_one_hue_and_members_are_its_shades() -> None:
    colours = planner_colours(_case1())
    for family, members in by_family(_case1()).items():
        hues = [_hue(colours[p.name]) for p in members]
        base = _hue(FAMILY_COLOURS[family])
        # Within a twelfth of the colour circle of the family's hue (grey has none).
        assert all(min(abs(h - base), 1 - abs(h - base)) < 1 / 12 for h in hues), family


def test_a_renamed_planner_keeps_its_colour_and_strangers_get_free_shades() -> None:
    options = {"kind": "ompl", "planner": "rrt_star", "space": "tip", "simplify": True}
    mine = PlannerIdentity("my_rrt_star", "ompl", options)
    assert planner_colours([mine])["my_rrt_star"] == planner_colour("ompl_rrt_star_tip", "ompl")
    # Beside the canonical one, the renamed copy gets another shade of the same family.
    both = planner_colours([mine, PlannerIdentity("ompl_rrt_star_tip", "ompl", options)])
    assert both["ompl_rrt_star_tip"] == planner_colour("ompl_rrt_star_tip", "ompl")
    assert both["my_rrt_star"] != both["ompl_rrt_star_tip"]
    strangers = [PlannerIdentity(f"new_{k}", "kind_nobody_knows") for k in range(40)]
    colours = planner_colours(strangers)
    assert len(set(colours.values())) == 40
    assert colours == planner_colours(strangers[::-1])  # by name, not by place


def test_planners_group_by_family_in_display_order_and_member_order() -> None:
    groups = by_family(reversed(_case1()))
    assert list(groups) == [k for k in FAMILY_KEYS if k not in ("line", "other")]
    for family, members in groups.items():
        canon = FAMILIES[FAMILY_KEYS.index(family)].members
        assert [p.name for p in members] == [m for m in canon if m in {p.name for p in members}]

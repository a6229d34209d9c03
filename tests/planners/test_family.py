"""Planner families: every shipped planner in a known family, the display order, the labels."""

from __future__ import annotations

import tomllib

import pytest

from planners import (
    FAMILIES,
    FAMILY_KEYS,
    OTHER_FAMILY,
    canonical_member,
    family_index,
    family_label,
    planner_family,
)
from planners.optimised import METAHEURISTICS, OPTIMIZERS
from tests.conftest import ROOT

#: The planner table of every shipped scenario and suite file, by (file, planner name).
SHIPPED = {
    (path.relative_to(ROOT).as_posix(), name): table
    for folder in ("scenarios", "suites")
    for path in sorted((ROOT / folder).glob("*.toml"))
    for name, table in tomllib.loads(path.read_text(encoding="utf-8")).get("planners", {}).items()
}

#: What the issue asks of each planner of case1.toml: its family.
CASE1 = {
    "bezier": "paper", "nurbs": "paper", "nurbs_uniform": "paper",
    "shortest": "tip_grid", "astar": "tip_grid", "theta_star": "tip_grid",
    "astar_joint": "joint_grid",
    **{f"ompl_{p}_tip{raw}": "sampling_tip"
       for p in ("rrt_connect", "rrt_star", "informed_rrt_star", "bit_star", "prm_star")
       for raw in ("", "_raw")},
    **{f"ompl_{p}_joint": "sampling_joint"
       for p in ("rrt_connect", "rrt_star", "informed_rrt_star", "bit_star", "prm_star")},
    "bezier_opt": "optimised", "nurbs_opt": "optimised",
    **{f"bezier_{o}": "metaheuristic" for o in ("pso", "sspidero", "woa", "gwo", "boa")},
}  # fmt: skip


def _family(table: dict) -> str:
    return planner_family(str(table.get("kind")), table)


def test_the_shipped_files_name_the_29_and_12_planners_the_issue_counts() -> None:
    assert len([k for k in SHIPPED if k[0] == "scenarios/case1.toml"]) == 29
    assert len([k for k in SHIPPED if k[0] == "suites/default.toml"]) == 12


def test_case1s_planners_are_in_the_families_the_issue_gives() -> None:
    got = {n: _family(t) for (f, n), t in SHIPPED.items() if f == "scenarios/case1.toml"}
    assert got == CASE1


@pytest.mark.parametrize(("where", "name"), sorted(SHIPPED))
def test_every_shipped_planner_is_a_known_member_of_a_known_family(where, name) -> None:
    table = SHIPPED[where, name]
    family = _family(table)
    assert family != OTHER_FAMILY
    # Its own name is a canonical member, and so is the name its options would give it.
    members = FAMILIES[family_index(family)].members
    assert name in members
    assert canonical_member("renamed", str(table["kind"]), table) in members


def test_the_families_are_in_display_order_with_the_fallback_last() -> None:
    assert FAMILY_KEYS == (
        "paper", "line", "tip_grid", "joint_grid", "sampling_tip", "sampling_joint",
        "optimised", "metaheuristic", OTHER_FAMILY,
    )  # fmt: skip
    assert [family_index(k) for k in FAMILY_KEYS] == list(range(len(FAMILY_KEYS)))
    labels = [family_label(k) for k in FAMILY_KEYS]
    assert len(set(labels)) == len(labels) and all(0 < len(x) <= 45 for x in labels)
    members = [m for f in FAMILIES for m in f.members]
    assert len(set(members)) == len(members)  # a member of one family only


def test_options_decide_the_family() -> None:
    assert planner_family("ompl", {"planner": "rrt_star"}) == "sampling_tip"  # default space
    assert planner_family("ompl", {"space": "joint"}) == "sampling_joint"
    assert planner_family("bezier_opt", {}) == "optimised"  # SLSQP by default
    assert planner_family("nurbs_opt", {"optimizer": "slsqp"}) == "optimised"
    for name in METAHEURISTICS:
        assert planner_family("nurbs_opt", {"optimizer": name}) == "metaheuristic"
        assert canonical_member("x", "nurbs_opt", {"optimizer": name}) == f"nurbs_{name}"
    assert set(OPTIMIZERS) == {"slsqp", *METAHEURISTICS}
    assert planner_family("rrt-connect-ultra", {}) == OTHER_FAMILY
    raw = {"planner": "bit_star", "space": "joint", "simplify": False}
    assert canonical_member("mine", "ompl", raw) == "ompl_bit_star_joint_raw"


def test_an_unknown_family_lists_the_known_ones() -> None:
    with pytest.raises(KeyError, match="known: paper, line, tip_grid"):
        family_label("spaghetti")

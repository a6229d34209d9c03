"""One colour per planner, the same in every figure and report: hue by family, shade by member.

A planner's colour follows from its name, kind and options, never from its place in a list:
its family (:func:`planners.planner_family`) picks the hue (:data:`FAMILY_COLOURS`), its
canonical member name (:func:`planners.canonical_member`) the shade, hand-picked per member
(:data:`FAMILY_SHADES`, in the order of :data:`planners.FAMILIES`). A planner that is no
canonical member, or whose shade another planner of the same set already holds, gets a
fallback shade of its family's hue, picked by a CRC-32 of its name and the next free one
after it, so that within one set (one figure, one report) no two planners share a colour.
"""

from __future__ import annotations

import colorsys
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from planners.family import (
    FAMILIES,
    FAMILY_KEYS,
    canonical_member,
    family_index,
    planner_family,
)

__all__ = [
    "FAMILY_COLOURS",
    "FAMILY_SHADES",
    "REFERENCE_COLOUR",
    "PlannerIdentity",
    "by_family",
    "family_shades",
    "planner_colour",
    "planner_colours",
]

#: Each family's hue, as a mid-tone colour ("#rrggbb"): a family of no listed members (and
#: every fallback shade) is a shade of it.
FAMILY_COLOURS: dict[str, str] = {
    "paper": "#e6550d",  # orange
    "line": "#636363",  # grey
    "tip_grid": "#31a354",  # green
    "joint_grid": "#8c510a",  # brown
    "sampling_tip": "#2171b5",  # blue
    "sampling_joint": "#6a51a3",  # purple
    "optimised": "#de2d26",  # red
    "metaheuristic": "#c51b8a",  # magenta
    "other": "#9c9c1a",  # olive
}

#: Each family's canonical shades, one per member of :data:`planners.FAMILIES`, in its order:
#: hand-picked shades of the family's hue. OMPL's planners and the metaheuristics each get a
#: hue of their own within the family, dark for the simplified path (the Bezier), light for
#: the raw one (the NURBS).
FAMILY_SHADES: dict[str, tuple[str, ...]] = {
    "paper": ("#d94801", "#8c2d04", "#fd8d3c"),
    "line": ("#636363",),
    "tip_grid": ("#00441b", "#238b45", "#74c476"),
    "joint_grid": ("#8c510a",),
    "sampling_tip": (
        "#08306b", "#4a6fa5",  # RRT-Connect
        "#1f77b4", "#7fb2dc",  # RRT*
        "#0b7a9e", "#5fbcd9",  # Informed RRT*
        "#3949ab", "#8c9eff",  # BIT*
        "#00838f", "#4dd0e1",  # PRM*
    ),
    "sampling_joint": (
        "#4a1486", "#9e7cc9",
        "#6a51a3", "#b4a7d6",
        "#8e24aa", "#ce93d8",
        "#5e35b1", "#9575cd",
        "#3f3d7a", "#8886c0",
    ),
    "optimised": ("#cb181d", "#fb6a4a"),
    "metaheuristic": (
        "#ae017e", "#e7298a", "#7a0177", "#c2185b", "#880e4f",  # Bezier
        "#f768a1", "#f4a3c8", "#c47ac0", "#f06292", "#e57399",  # NURBS
    ),
    "other": (),
}  # fmt: skip

#: The colour the reference path is drawn in beside other planners for comparison.
REFERENCE_COLOUR = "#000000"

#: Lightness of the darkest and the lightest fallback shade (HLS, 0 black, 1 white).
_LIGHTNESS = (0.25, 0.6)
#: Fallback shades per family before their sequence turns the hue a little further.
_FALLBACK_SLOTS = 16


@dataclass(frozen=True)
class PlannerIdentity:
    """What decides a planner's family and colour.

    Attributes:
        name: the planner's name in its scenario or suite.
        kind: its kind.
        options: its ``[planners.NAME]`` table (``kind`` may be in it).
    """

    name: str
    kind: str
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def family(self) -> str:
        """The planner's family key (:func:`planners.planner_family`)."""
        return planner_family(self.kind, self.options)

    @property
    def member(self) -> str:
        """The planner's canonical member name (:func:`planners.canonical_member`)."""
        return canonical_member(self.name, self.kind, self.options)


def _hex(h: float, lightness: float, s: float) -> str:
    r, g, b = colorsys.hls_to_rgb(h % 1.0, lightness, s)
    return "#" + "".join(f"{round(255 * c):02x}" for c in (r, g, b))


def _hls(family: str) -> tuple[float, float, float]:
    c = FAMILY_COLOURS[family]
    r, g, b = (int(c[i : i + 2], 16) / 255 for i in (1, 3, 5))
    return colorsys.rgb_to_hls(r, g, b)


def family_shades(family: str) -> tuple[str, ...]:
    """The canonical shades of a family, one per member of :data:`planners.FAMILIES`, in
    its members' order ("#rrggbb").

    Raises:
        KeyError: an unknown family key; the message lists the known ones.
    """
    family_index(family)
    return FAMILY_SHADES[family]


def _fallback_shade(family: str, slot: int) -> str:
    """The ``slot``-th fallback shade of a family: its hue turned a little, lightness spread
    by the golden ratio."""
    h, _, s = _hls(family)
    lo, hi = _LIGHTNESS
    turn = 0.04 + 0.01 * (slot // _FALLBACK_SLOTS)
    fraction = (0.5 + 0.618034 * slot) % 1.0
    return _hex(h + turn, lo + (hi - lo) * fraction, s)


def planner_colours(planners: Iterable[PlannerIdentity]) -> dict[str, str]:
    """The colour of each planner of a set ("#rrggbb"), no two alike.

    A planner whose name is a canonical member of its family gets that member's shade; then
    (by name) one whose canonical member name is a free canonical shade gets it; the rest,
    by name, the first free fallback shade from one their name's CRC-32 picks. A name given
    twice keeps its first identity.

    Args:
        planners: the set's planners.

    Returns:
        Planner name -> colour, in the order the planners came.
    """
    unique: dict[str, PlannerIdentity] = {}
    for p in planners:
        unique.setdefault(p.name, p)
    taken: set[str] = set()
    out: dict[str, str] = {}

    def canonical(p: PlannerIdentity) -> str | None:
        members = FAMILIES[family_index(p.family)].members
        return family_shades(p.family)[members.index(p.member)] if p.member in members else None

    for p in unique.values():
        if p.name == p.member and (c := canonical(p)) is not None:
            out[p.name] = c
            taken.add(c)
    rest = sorted((p for p in unique.values() if p.name not in out), key=lambda p: p.name)
    for p in rest:
        c = canonical(p)
        if c is not None and c not in taken:
            out[p.name] = c
            taken.add(c)
    for p in rest:
        if p.name in out:
            continue
        slot = zlib.crc32(p.name.encode("utf-8")) % _FALLBACK_SLOTS
        while (shade := _fallback_shade(p.family, slot)) in taken:
            slot += 1
        out[p.name] = shade
        taken.add(shade)
    return {name: out[name] for name in unique}


def planner_colour(name: str, kind: str, options: Mapping[str, Any] | None = None) -> str:
    """The colour of one planner on its own ("#rrggbb"): its shade in :func:`planner_colours`
    of a set where no other planner claims it."""
    return planner_colours([PlannerIdentity(name, kind, options or {})])[name]


def by_family(planners: Iterable[PlannerIdentity]) -> dict[str, list[PlannerIdentity]]:
    """The planners grouped by family: families in display order (only those present), each
    family's canonical members in the family's order, then the rest as they came."""
    groups: dict[str, list[PlannerIdentity]] = {}
    for p in planners:
        groups.setdefault(p.family, []).append(p)

    def order(p: PlannerIdentity) -> int:
        members = FAMILIES[family_index(p.family)].members
        return members.index(p.member) if p.member in members else len(members)

    return {k: sorted(groups[k], key=order) for k in FAMILY_KEYS if k in groups}

"""Planner families for figures and tables: which family a planner belongs to, from its table.

A family groups planners that work alike (the paper's curves, the tip-space grids, OMPL in
joint space, ...). :data:`FAMILIES` lists them in their fixed display order, each with a
short label and its canonical members: the planner names the shipped scenarios and suites
use, in the order their shades go (``harness.bench.colours``). :func:`planner_family` reads
only a planner's ``kind`` and its options, so it loads no planner module.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "FAMILIES",
    "FAMILY_KEYS",
    "OTHER_FAMILY",
    "Family",
    "canonical_member",
    "family_index",
    "family_label",
    "planner_family",
]


@dataclass(frozen=True)
class Family:
    """One planner family.

    Attributes:
        key: its identifier, as :func:`planner_family` returns it.
        label: a short human label for legends and panel titles.
        members: canonical planner names of the family, in shade order (a planner of the
            family under another name still belongs to it: see :func:`canonical_member`).
    """

    key: str
    label: str
    members: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.key or not self.label:
            raise ValueError("a family needs a key and a label")
        if len(set(self.members)) != len(self.members):
            raise ValueError(f"family {self.key!r} names a member twice")


_OMPL = ("rrt_connect", "rrt_star", "informed_rrt_star", "bit_star", "prm_star")
_METAHEURISTICS = ("pso", "sspidero", "woa", "gwo", "boa")

#: The family of a planner no rule knows (an unknown kind); always displayed last.
OTHER_FAMILY = "other"

#: Every family, in display order; :data:`OTHER_FAMILY` last.
FAMILIES: tuple[Family, ...] = (
    Family("paper", "paper's curves (Bezier, NURBS)", ("bezier", "nurbs", "nurbs_uniform")),
    Family("line", "straight line", ("line",)),
    Family("tip_grid", "reference and tip-space grids", ("shortest", "astar", "theta_star")),
    Family("joint_grid", "joint-space grid (A*)", ("astar_joint",)),
    Family(
        "sampling_tip",
        "sampling in tip space (OMPL)",
        tuple(f"ompl_{p}_tip{raw}" for p in _OMPL for raw in ("", "_raw")),
    ),
    Family(
        "sampling_joint",
        "sampling in joint space (OMPL)",
        tuple(f"ompl_{p}_joint{raw}" for p in _OMPL for raw in ("", "_raw")),
    ),
    Family("optimised", "optimised curves (SLSQP)", ("bezier_opt", "nurbs_opt")),
    Family(
        "metaheuristic",
        "metaheuristic curves (mealpy, opytimizer)",
        tuple(f"{c}_{o}" for c in ("bezier", "nurbs") for o in _METAHEURISTICS),
    ),
    Family(OTHER_FAMILY, "other planners", ()),
)

#: The family keys in display order.
FAMILY_KEYS: tuple[str, ...] = tuple(f.key for f in FAMILIES)

_BY_KEY = {f.key: f for f in FAMILIES}
#: Kinds whose family is the kind alone.
_KIND_FAMILY = {
    "bezier": "paper",
    "nurbs": "paper",
    "line": "line",
    "shortest": "tip_grid",
    "astar": "tip_grid",
    "theta_star": "tip_grid",
    "astar_joint": "joint_grid",
}
#: The optimised planners' gradient optimisers; any other ``optimizer`` is a metaheuristic.
_GRADIENT_OPTIMIZERS = frozenset({"slsqp"})


def planner_family(kind: str, options: Mapping[str, Any]) -> str:
    """The family of a planner: a key of :data:`FAMILIES`.

    Args:
        kind: the planner's kind (its table's ``kind``).
        options: its ``[planners.NAME]`` table (``kind`` may be in it too): OMPL's ``space``
            (``"tip"``, the default, or ``"joint"``), the optimised curves' ``optimizer``
            (``"slsqp"``, the default, or a metaheuristic's name).

    Returns:
        The family key; :data:`OTHER_FAMILY` for a kind no rule knows.
    """
    if kind in _KIND_FAMILY:
        return _KIND_FAMILY[kind]
    if kind == "ompl":
        return "sampling_joint" if options.get("space", "tip") == "joint" else "sampling_tip"
    if kind in ("bezier_opt", "nurbs_opt"):
        optimizer = str(options.get("optimizer", "slsqp"))
        return "optimised" if optimizer in _GRADIENT_OPTIMIZERS else "metaheuristic"
    return OTHER_FAMILY


def canonical_member(name: str, kind: str, options: Mapping[str, Any]) -> str:
    """The canonical name of a planner within its family, which decides its shade.

    The planner's own name where its family lists it; otherwise the name the shipped files
    would give a planner of these options (``ompl_{planner}_{space}`` with ``_raw`` when
    unsimplified, ``{curve}_{optimizer}`` for a metaheuristic, the kind for the rest), which
    may or may not be one the family lists.

    Args:
        name: the planner's name in its scenario or suite.
        kind: its kind.
        options: its table.
    """
    family = _BY_KEY[planner_family(kind, options)]
    if name in family.members:
        return name
    if kind == "ompl":
        space = options.get("space", "tip")
        raw = "" if options.get("simplify", True) else "_raw"
        return f"ompl_{options.get('planner', '')}_{space}{raw}"
    if family.key == "metaheuristic":
        return f"{kind.removesuffix('_opt')}_{options.get('optimizer', '')}"
    return kind


def family_label(key: str) -> str:
    """The short human label of family ``key``.

    Raises:
        KeyError: an unknown key; the message lists the known ones.
    """
    if key not in _BY_KEY:
        raise KeyError(f"unknown planner family {key!r}; known: {', '.join(FAMILY_KEYS)}")
    return _BY_KEY[key].label


def family_index(key: str) -> int:
    """The place of family ``key`` in the display order (0 first).

    Raises:
        KeyError: an unknown key; the message lists the known ones.
    """
    family_label(key)
    return FAMILY_KEYS.index(key)

"""The reference against an oracle that shares none of its code: scipy's Dijkstra on a
16-connected grid of the numpy classifier, shortened, for an upper bound, and that grid's
length over the stencil's worst detour for a lower bound."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario, parse_scenario
from harness.sweep.generator import generate_scenario
from harness.sweep.suite import load_suite
from planners.grid.shortest import DEFAULT_SAFETY_CM, shortest_path
from tests.oracles import grid_shortest_bounds

ROOT = Path(__file__).resolve().parents[3]

#: The reference's length is stable to this [cm] (its refinement's own resolution).
STABLE_CM = 0.01


def _scene(name: str) -> Scenario:
    """A shipped case, the mirrored elbow-down case 2, or a scene of the default suite."""
    if name.startswith("case"):
        return load_scenario(ROOT / "scenarios" / f"{name}.toml")
    if name == "mirrored":
        return load_scenario(ROOT / "tests" / "data" / "case2_mirrored_elbow_down.toml")
    family, index = name.rsplit("_", 1)
    made = generate_scenario(
        load_suite(ROOT / "suites" / "default.toml"), family, int(index), reference=False
    )
    return parse_scenario(tomllib.loads(made.toml), file=f"<{name}>")


@pytest.mark.parametrize(
    "name",
    [
        "case1",  # the paper's cases
        "case2",
        "mirrored",  # elbow-down
        "dense_00003",  # narrow passages the 1 cm grid misses
        "dense_00014",  # where a corner once stayed stuck, 1 cm longer than this
        "thick_links_00002",  # thick links
        "thick_links_00009",  # thick links, elbow-down
        "rectangles_00005",  # elbow-down among rectangles
    ],
)
def test_the_reference_lies_between_the_oracles_bounds(name: str) -> None:
    scenario = _scene(name)
    margin = scenario.min_clearance_cm + DEFAULT_SAFETY_CM
    lower, upper, _ = grid_shortest_bounds(scenario, margin)
    found = shortest_path(scenario)
    assert found.length_cm <= upper + STABLE_CM, "an oracle path is shorter than the reference"
    assert found.length_cm >= lower, "the reference is shorter than any grid path allows"

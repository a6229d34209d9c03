"""Small scenarios written on the fly for the grid planners' tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario

ARM = """
[arm]
link_lengths = [30.0, 20.0]
link_radius = 0.0
configuration = "elbow-up"
shoulder_limits = [{s0}, {s1}]
elbow_limits = [-2.4188584057763776, 2.4188584057763776]
max_velocity = [1.0, 1.5]
max_acceleration = [2.0, 3.0]

[workspace]
x_range = [-50.0, 50.0]
y_range = [0.0, 50.0]
"""


@pytest.fixture
def make_scenario(tmp_path: Path) -> Callable[..., Scenario]:
    """Write a scenario with the paper's arm and the given task, obstacles and planners."""

    def make(
        start: tuple[float, float],
        goal: tuple[float, float],
        obstacles: str = "",
        planners: str = '[planners.shortest]\nkind = "shortest"\n',
        *,
        shoulder: tuple[float, float] = (0.0, 3.141592653589793),
        task: str = "",
        name: str = "made",
    ) -> Scenario:
        text = (
            f'format = 1\nname = "{name}"\n'
            + ARM.format(s0=shoulder[0], s1=shoulder[1])
            + f"\n[task]\nstart = [{start[0]}, {start[1]}]\ngoal = [{goal[0]}, {goal[1]}]\n"
            + task
            + "\n"
            + obstacles
            + "\n"
            + planners
        )
        path = tmp_path / f"{name}.toml"
        path.write_text(text, encoding="utf-8")
        return load_scenario(path)

    return make

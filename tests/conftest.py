"""Shared fixtures: the shipped scenarios, edited copies of them, and trajectories planned now;
and how the tests share the machine under pytest-xdist."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from harness.bench.run import plan_scenario
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
DATA = Path(__file__).resolve().parent / "data"

#: The pytest-xdist group (``make test`` runs ``--dist loadgroup``) whose tests run one at a
#: time on one worker, while the other workers take the rest: the simulated boards' tests
#: (tests/hw/conftest.py puts them here). simavr runs paced to the wall clock, and a board
#: starved of CPU misses its deadlines.
SERIAL_GROUP = "serial"
#: How far a pytest-xdist worker lowers its priority (``os.nice``) when its first test is
#: outside :data:`SERIAL_GROUP`. The serial group, the largest unit of work, goes first to
#: one worker (pytest-xdist hands out the units with the most tests first); the others yield
#: to it, so that its simulator, and the host talking to it, get the CPU they need before
#: the CPU-bound tests (and the busy processes some of them start on purpose) take the rest.
#: Processes a test starts inherit its worker's priority. The lowest priority (19: a CPU
#: weight of 15 against 1024): with two CPU-bound workers at 10 (weight 110) beside it, one
#: run in eight of the 10% line-fault test still ended in an underrun, the host starved.
YIELDING_NICE = 19
_started = pytest.StashKey[bool]()

#: The trajectories :func:`planned` makes: every shipped case with every planner.
PLANNED_CASES = ("case1", "case2")
PLANNED_PLANNERS = ("bezier", "nurbs", "nurbs_uniform")
PLANNED = tuple(f"{case}_{planner}" for case in PLANNED_CASES for planner in PLANNED_PLANNERS)


def pytest_runtest_setup(item: pytest.Item) -> None:
    """At a pytest-xdist worker's first test: yield the CPU (:data:`YIELDING_NICE`) unless
    that test is in :data:`SERIAL_GROUP`."""
    if item.config.stash.get(_started, False) or "PYTEST_XDIST_WORKER" not in os.environ:
        return
    item.config.stash[_started] = True
    groups = {
        m.args[0] if m.args else m.kwargs.get("name") for m in item.iter_markers("xdist_group")
    }
    if SERIAL_GROUP not in groups:
        os.nice(YIELDING_NICE)


@pytest.fixture(scope="session")
def case1() -> Scenario:
    return load_scenario(SCENARIOS / "case1.toml")


@pytest.fixture(scope="session")
def case2() -> Scenario:
    return load_scenario(SCENARIOS / "case2.toml")


@pytest.fixture(scope="session")
def planned(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Trajectory files planned by this checkout, once per session, in a temporary folder.

    Integration tests read these instead of the committed ``results/``, so a regression in a
    planner or the time law shows in ``make test``. The scenarios are copied beside the
    trajectories (``scenarios/`` and ``results/`` in one temporary root), so each file's
    relative ``scenario_file`` resolves only there: a copy of a trajectory elsewhere in a
    test's ``tmp_path`` has no scenario, as a file moved away from its scenario would not.

    Returns:
        ``CASE_PLANNER`` (the names of :data:`PLANNED`) to the ``.npz`` path.
    """
    root = tmp_path_factory.mktemp("planned")
    (root / "scenarios").mkdir()
    files = {}
    for case in PLANNED_CASES:
        source = shutil.copy(SCENARIOS / f"{case}.toml", root / "scenarios" / f"{case}.toml")
        scenario = load_scenario(source)
        for planner in PLANNED_PLANNERS:
            run = plan_scenario(scenario, planner)
            name = f"{case}_{planner}"
            files[name] = run.trajectory.save(root / "results" / f"{name}.npz")
    return files


@pytest.fixture
def edited_case(tmp_path: Path) -> Callable[..., Path]:
    """Write case2.toml with text replacements to a temporary file and return its path."""

    def make(*replacements: tuple[str, str], name: str = "edited.toml") -> Path:
        text = (SCENARIOS / "case2.toml").read_text(encoding="utf-8")
        for old, new in replacements:
            assert old in text, f"fixture text not found: {old!r}"
            text = text.replace(old, new, 1)
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return make

"""Imports go one way: the harness core loads no planner (issue 8, section 7)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import ROOT

CORE = (
    "harness.core.scenario",
    "harness.core.fields",
    "harness.core.geometry",
    "harness.core.kinematics",
    "harness.core.collision",
    "harness.core.workspace",
    "harness.core.trajectory",
)


@pytest.mark.parametrize("module", CORE)
def test_a_core_module_imports_no_planner(module: str) -> None:
    code = (
        f"import sys, {module}\n"
        "bad = sorted(m for m in sys.modules if m == 'planners' or m.startswith('planners.'))\n"
        "print(','.join(bad))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "", f"{module} loads {done.stdout.strip()}"


def test_loading_a_scenario_builds_no_planner() -> None:
    code = (
        "import sys\nfrom harness.core.scenario_file import load_scenario\n"
        "sc = load_scenario('scenarios/case1.toml')\n"
        "print(type(sc.planners['bezier']).__name__, 'planners' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert done.stdout.split() == ["PlannerSpec", "False"]

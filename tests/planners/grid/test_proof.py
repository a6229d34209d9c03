"""The proof of disconnection: a blocked cell holds no free pose, it proves walled-in starts,
and it never claims disconnection where a path exists."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from harness.core.collision import clearance
from harness.core.kinematics import forward_kinematics
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario, parse_scenario
from harness.sweep.generator import generate_scenario
from harness.sweep.suite import load_suite
from planners import NoPath, build_planner
from planners.grid import _proof, shortest
from planners.grid._proof import BLOCKED, FREE, prove_disconnected

ROOT = Path(__file__).resolve().parents[3]


def _generated(name: str) -> Scenario:
    family, index = name.rsplit("_", 1)
    made = generate_scenario(
        load_suite(ROOT / "suites" / "default.toml"), family, int(index), reference=False
    )
    return parse_scenario(tomllib.loads(made.toml), file=f"<{name}>")


#: Poses :func:`_free_poses` measures at once: numpy's arrays then stay in the CPU's cache
#: (a large batch is about a third faster so); each pose's answer is the same either way.
CLEARANCE_CHUNK = 32_768


def _free_poses(scenario: Scenario, q: np.ndarray, margin_cm: float) -> np.ndarray:
    """The plain numpy rules: tip in the rectangle, in the joint limits, clearance kept."""
    _, tip = forward_kinematics(scenario.arm, q)
    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    ok = (tip[:, 0] >= x0) & (tip[:, 0] <= x1) & (tip[:, 1] >= y0) & (tip[:, 1] <= y1)
    ok &= scenario.arm.within_limits(q)
    if scenario.obstacles and ok.any():
        # The clearance of the poses that pass the rules above: the others are not free.
        kept = q[ok]
        c = np.concatenate(
            [
                clearance(scenario.arm, scenario.obstacles, kept[k : k + CLEARANCE_CHUNK]).min(
                    axis=1
                )
                for k in range(0, len(kept), CLEARANCE_CHUNK)
            ]
        )
        ok[ok] = (c >= margin_cm) if margin_cm > 0.0 else (c > 0.0)
    return ok


@pytest.mark.parametrize("name", ["cluttered_00024", "dense_00035", "thick_links_00002"])
@pytest.mark.parametrize("cells", [64, 1024])
def test_a_blocked_cell_holds_no_free_pose_and_a_free_cell_no_other(name: str, cells: int) -> None:
    scenario = _generated(name)
    rng = np.random.default_rng(0)
    (s_lo, s_hi), (e_lo, e_hi) = _proof._domain(scenario)
    width = np.array([(s_hi - s_lo) / cells, (e_hi - e_lo) / (cells // 2)])
    centres = np.stack([rng.uniform(s_lo, s_hi, 4000), rng.uniform(e_lo, e_hi, 4000)], axis=1)
    state = _proof._classify(
        scenario, _proof._Clearance(scenario), centres, (width[0] / 2, width[1] / 2), 0.0
    )
    assert (state == BLOCKED).sum() > 50 and (state == FREE).sum() > 50
    offsets = rng.uniform(-0.5, 0.5, (len(centres), 30, 2)) * width
    # Only the cells found blocked or free are checked: the oracle measures their poses.
    decided = (state == BLOCKED) | (state == FREE)
    state, centres, offsets = state[decided], centres[decided], offsets[decided]
    poses = (centres[:, None, :] + offsets).reshape(-1, 2)
    free = _free_poses(scenario, poses, 0.0).reshape(len(centres), 30)
    assert not free[state == BLOCKED].any(), "a blocked cell holds a free pose"
    inside = scenario.arm.within_limits(poses).reshape(len(centres), 30)
    assert free[state == FREE][inside[state == FREE]].all(), "a free cell holds a blocked pose"


@pytest.mark.parametrize("name", ["cluttered_00024", "dense_00035"])
def test_generated_scenes_without_a_path_are_proved_disconnected(name: str) -> None:
    scenario = _generated(name)
    proof = prove_disconnected(scenario, 0.0)
    assert proof is not None and proof.bound_cm > 0.0
    with pytest.raises(NoPath) as err:
        build_planner(scenario, "shortest").solve(scenario, budget_s=30.0, seed=0)
    assert err.value.reason == "disconnected"
    assert "proved" in err.value.detail


@pytest.mark.parametrize("name", ["dense_00003", "dense_00022", "dense_00038"])
def test_a_narrow_passage_is_never_proved_closed_and_the_reference_finds_it(name: str) -> None:
    scenario = _generated(name)
    assert prove_disconnected(scenario, 0.0) is None
    found = build_planner(scenario, "shortest").solve(scenario, budget_s=30.0, seed=0)
    astar = build_planner(scenario, "astar").solve(scenario, budget_s=30.0, seed=0)
    length = float(np.hypot(*np.diff(found.path.xy, axis=0).T).sum())
    assert length <= float(np.hypot(*np.diff(astar.path.xy, axis=0).T).sum()) + 0.01


def test_without_a_proof_no_route_is_unresolved_not_disconnected(monkeypatch) -> None:
    scenario = _generated("dense_00035")
    monkeypatch.setattr(shortest, "prove_disconnected", lambda *a, **k: None)
    with pytest.raises(NoPath) as err:
        build_planner(scenario, "shortest").solve(scenario, budget_s=30.0, seed=0)
    assert err.value.reason == "unresolved"


def test_the_proof_refuses_a_workspace_below_the_base() -> None:
    scenario = load_scenario(ROOT / "scenarios" / "case1.toml")
    low = dataclasses.replace(
        scenario, workspace=dataclasses.replace(scenario.workspace, y_range=(-5.0, 50.0))
    )
    assert prove_disconnected(low, 0.0) is None

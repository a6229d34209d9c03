"""Speed of the twin (``hw.replay --sim --twin``): decoding the pin log of a 3 s trajectory,
posing MuJoCo at every executed pose and comparing with the plan. Target: no more than the
simulator's own run time plus 1 s (the simulator runs at wall-clock pace).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness.sim.replay import load_replay_inputs
from hw.config import load_config
from hw.plan import plan_steps
from hw.twin.compare import compare
from hw.twin.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("twin")
    subprocess.run(
        [
            *(sys.executable, "-m", "harness", "plan", str(ROOT / "scenarios" / "case1.toml")),
            *("--planner", "bezier", "--out", str(folder)),
        ],
        check=True,
        capture_output=True,
        cwd=ROOT,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    trajectory, scenario, model = load_replay_inputs(folder / "case1_bezier.npz")
    config = load_config()
    run = simulate(trajectory, config, scenario, model, log_dir=folder)
    from hw.pinlog import read_pin_log

    pins = read_pin_log(folder / "pins.bin")
    plan = plan_steps(config, trajectory.time_s, trajectory.q_rad)
    print(
        f"\ntwin of a {trajectory.duration_s:.2f} s trajectory: simulator run "
        f"{run.simulator_s:.2f} s, twin {run.twin_s:.3f} s (target <= simulator + 1 s)"
    )
    return trajectory, plan, pins, config, scenario, model, run


def test_twin_replay_3s_trajectory(benchmark, recorded) -> None:
    trajectory, plan, pins, config, scenario, model, run = recorded
    benchmark.extra_info["simulator_run_s"] = run.simulator_s
    report = benchmark(compare, trajectory, plan, pins, config, scenario, model)
    assert report.complete

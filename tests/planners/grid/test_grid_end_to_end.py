"""The grid planners' trajectories through everything the paper's curves go through.

Plan, time, certify and write (``python -m harness plan``), then re-check the written
trajectory densely with a plain loop that shares no code with the planners' checker, replay
it in MuJoCo, and turn it into stepper moves as ``hw.replay --dry-run`` does.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.core.trajectory import load_trajectory
from harness.core.workspace import PointClass
from harness.sim.model import build_model
from harness.sim.replay import kinematic_replay
from hw.config import load_config
from hw.plan import plan_steps
from tests.conftest import SCENARIOS
from tests.oracles import classify_loop, fk_loop


@pytest.mark.parametrize("planner", ["shortest", "astar", "astar_joint", "theta_star"])
@pytest.mark.parametrize("case", ["case1", "case2"])
def test_written_trajectory_is_free_between_samples_replays_and_fits_the_motors(
    request, case: str, planner: str, tmp_path: Path
) -> None:
    sc = request.getfixturevalue(case)
    code = main(
        ["plan", str(SCENARIOS / f"{case}.toml"), "--planner", planner, "--out", str(tmp_path)]
    )
    assert code == 0
    traj = load_trajectory(tmp_path / f"{case}_{planner}.npz")
    # Joint-linear motion between written samples, 20 steps each, re-checked pose by pose.
    q = traj.q_rad
    frac = np.linspace(0.0, 1.0, 21)[:-1]
    dense = (q[:-1, None, :] + frac[None, :, None] * np.diff(q, axis=0)[:, None, :]).reshape(-1, 2)
    dense = np.concatenate([dense[:: max(len(dense) // 2000, 1)], q[-1:]])
    if planner != "astar_joint":  # the tip-space planners stay on the scenario's IK branch
        tips = fk_loop(sc.arm.link_lengths, dense)
        assert all(classify_loop(sc, x, y)[0] == PointClass.ACCEPTABLE for x, y in tips)
    else:  # any branch: both links against every disc, one pose at a time
        lo, hi = np.array(sc.arm.shoulder_limits), np.array(sc.arm.elbow_limits)
        assert np.all((dense[:, 0] >= lo[0]) & (dense[:, 0] <= lo[1]))
        assert np.all((dense[:, 1] >= hi[0]) & (dense[:, 1] <= hi[1]))
        l1 = sc.arm.link_lengths[0]
        for (t1, _), tip in zip(dense, fk_loop(sc.arm.link_lengths, dense), strict=True):
            elbow = np.array([l1 * math.cos(t1), l1 * math.sin(t1)])
            for ob in sc.obstacles:
                c = np.asarray(ob.center)
                for a, b in ((np.zeros(2), elbow), (elbow, tip)):
                    t = np.clip(np.dot(c - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
                    assert math.dist(a + t * (b - a), c) > ob.radius
    report = kinematic_replay(build_model(sc), sc, q)
    assert report.disagreements.size == 0
    assert report.mujoco_contact_samples.size == 0
    steps = plan_steps(load_config(), traj.time_s, traj.q_rad)
    assert all(ax.moves.size for ax in steps.axes)

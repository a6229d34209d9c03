"""The arm's inverse dynamics against MuJoCo's own (`mj_inverse`) on the shipped model, and the
mass matrix against MuJoCo's (`mj_mulM` on unit vectors), on random states inside the joint
limits."""

from __future__ import annotations

import numpy as np
import pytest

from harness.core.dynamics import ArmDynamics, inverse_dynamics, mass_matrix
from harness.sim.model import arm_dynamics
from tests.conftest import ROOT

mujoco = pytest.importorskip("mujoco")

# The parameters come from the model file (harness.sim.model.arm_dynamics): the same numbers
# as MuJoCo's, through a different algorithm.


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(ROOT / "models" / "planar2r.xml"))


def _random_states(model, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    # 1% inside the limits: no limit constraint is active, so MuJoCo adds no constraint force.
    span = hi - lo
    q = rng.uniform(lo + 0.01 * span, hi - 0.01 * span, size=(n, 2))
    qd = rng.uniform(-3.0, 3.0, size=(n, 2))
    qdd = rng.uniform(-20.0, 20.0, size=(n, 2))
    return q, qd, qdd


def test_the_torques_equal_mujocos_inverse_dynamics_to_a_micro_newton_metre(model) -> None:
    dyn = arm_dynamics(model)
    q, qd, qdd = _random_states(model, 500)
    ours = inverse_dynamics(dyn, q, qd, qdd)
    data = mujoco.MjData(model)
    for k in range(len(q)):
        data.qpos[:], data.qvel[:], data.qacc[:] = q[k], qd[k], qdd[k]
        mujoco.mj_inverse(model, data)
        assert data.nefc == 0  # no contact, no limit: the torque is the dynamics' alone
        np.testing.assert_allclose(ours[k], data.qfrc_inverse, rtol=0, atol=1e-6)


def test_the_mass_matrix_equals_mujocos(model) -> None:
    dyn = arm_dynamics(model)
    q, _, _ = _random_states(model, 100, seed=1)
    data = mujoco.MjData(model)
    ours = mass_matrix(dyn, q)
    column = np.zeros(2)
    for k in range(len(q)):
        data.qpos[:] = q[k]
        mujoco.mj_forward(model, data)
        full = np.zeros((2, 2))
        for j, unit in enumerate(np.eye(2)):
            mujoco.mj_mulM(model, data, column, unit)  # M times a unit vector: a column of M
            full[:, j] = column
        np.testing.assert_allclose(ours[k], full, rtol=0, atol=1e-12)


def test_the_torques_are_not_those_of_a_model_without_the_coupling(model) -> None:
    # The oracle can tell: without the second link's coupling (its mass at the elbow only) the
    # torques differ from MuJoCo's by far more than the tolerance.
    dyn = arm_dynamics(model)
    q, qd, qdd = _random_states(model, 50, seed=2)
    decoupled = ArmDynamics(**{**dyn.__dict__, "c2_m": 0.0})
    gap = np.abs(inverse_dynamics(decoupled, q, qd, qdd) - inverse_dynamics(dyn, q, qd, qdd))
    assert gap.max() > 1e-2

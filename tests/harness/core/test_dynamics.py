"""The arm's dynamics on its own: friction's sign, and the refusals of bad parameters and
shapes (tests/harness/sim/test_dynamics_against_mujoco.py checks the torques against MuJoCo's)."""

from __future__ import annotations

import numpy as np
import pytest

from harness.core.dynamics import ArmDynamics, inverse_dynamics


def test_coulomb_friction_opposes_the_motion_and_vanishes_at_rest() -> None:
    dyn = ArmDynamics(0.3, 0.45, 0.2, 0.15, 0.1, 0.0035, 0.0007, coulomb_nm=(0.05, 0.02))
    still = ArmDynamics(**{**dyn.__dict__, "coulomb_nm": (0.0, 0.0)})
    q = np.array([[1.0, -0.5]] * 3)
    qd = np.array([[0.2, -0.3], [0.0, 0.0], [-1.0, 2.0]])
    extra = inverse_dynamics(dyn, q, qd, np.zeros((3, 2))) - inverse_dynamics(
        still, q, qd, np.zeros((3, 2))
    )
    np.testing.assert_allclose(extra, [[0.05, -0.02], [0.0, 0.0], [-0.05, 0.02]], atol=1e-15)


@pytest.mark.parametrize(
    ("field", "value"), [("m1_kg", -1.0), ("i2_kgm2", float("nan")), ("damping_nms", (0.1,))]
)
def test_a_bad_parameter_is_refused_naming_it(field: str, value: object) -> None:
    good = {
        "l1_m": 0.3, "m1_kg": 0.45, "m2_kg": 0.2, "c1_m": 0.15, "c2_m": 0.1,
        "i1_kgm2": 0.0035, "i2_kgm2": 0.0007,
    }  # fmt: skip
    with pytest.raises(ValueError, match=field):
        ArmDynamics(**{**good, field: value})


def test_joint_arrays_of_other_shapes_are_refused() -> None:
    dyn = ArmDynamics(0.3, 0.45, 0.2, 0.15, 0.1, 0.0035, 0.0007)
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        inverse_dynamics(dyn, np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((3, 2)))

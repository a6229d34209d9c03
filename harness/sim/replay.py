"""Replaying a trajectory in MuJoCo: kinematically against the geometric analysis, and under
physics with the joint actuators (the paper's future work: a dynamic model of the arm)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from harness.core.collision import link_clearance
from harness.core.errors import TrajectoryFileError
from harness.core.scenario import Scenario
from harness.core.trajectory import Trajectory, load_trajectory, trajectory_scenario
from harness.sim.model import CM_PER_M, ArmModel, build_model

__all__ = [
    "CONTACT_TOLERANCE_CM",
    "DynamicReport",
    "KinematicReport",
    "dynamic_replay",
    "kinematic_replay",
    "load_replay_inputs",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
# Where the geometric clearance lies within this band of zero, the two sides may disagree
# on contact without it counting: MuJoCo's convex solver is accurate to about 1e-4 cm.
CONTACT_TOLERANCE_CM = 1e-3
# A stepper that lags its commanded angle by more than one full step (1.8 deg) can lose
# steps; the dynamic replay flags a trajectory that needs more.
FULL_STEP_MRAD = 2.0 * math.pi / 200.0 * 1e3
SETTLE_S = 0.2


@dataclass(frozen=True)
class KinematicReport:
    """MuJoCo's collision detection beside the geometric analysis, sample by sample.

    Attributes:
        mujoco_distance_cm: MuJoCo's signed distance per sample, link and obstacle, corrected
            for the capsule radius, shape (N, 2, M) [cm].
        geometric_clearance_cm: the geometric clearance, same shape [cm].
        mujoco_contact: where MuJoCo's contact list has a contact of that link and obstacle
            (penetrating by more than the capsule radius correction), shape (N, 2, M).
        tolerance_cm: the band around zero clearance in which disagreement does not count.
    """

    mujoco_distance_cm: FloatArray
    geometric_clearance_cm: FloatArray
    mujoco_contact: BoolArray
    tolerance_cm: float = CONTACT_TOLERANCE_CM

    @property
    def geometric_contact(self) -> BoolArray:
        """Where a link overlaps an obstacle by the geometric analysis, shape (N, 2, M)."""
        return self.geometric_clearance_cm < 0.0

    @property
    def mujoco_contact_samples(self) -> NDArray[np.intp]:
        """Samples where MuJoCo reports a contact."""
        return np.flatnonzero(self.mujoco_contact.any(axis=(1, 2)))

    @property
    def geometric_contact_samples(self) -> NDArray[np.intp]:
        """Samples where the geometric analysis finds a contact."""
        return np.flatnonzero(self.geometric_contact.any(axis=(1, 2)))

    @property
    def disagreements(self) -> NDArray[np.intp]:
        """Samples where the two sides disagree on contact outside the tolerance band."""
        differ = self.mujoco_contact != self.geometric_contact
        outside = np.abs(self.geometric_clearance_cm) > self.tolerance_cm
        return np.flatnonzero((differ & outside).any(axis=(1, 2)))

    @property
    def max_clearance_difference_cm(self) -> float:
        """Largest |MuJoCo distance - geometric clearance| over all samples and pairs [cm]."""
        if self.mujoco_distance_cm.size == 0:
            return 0.0
        return float(np.abs(self.mujoco_distance_cm - self.geometric_clearance_cm).max())

    def summary(self) -> str:
        """One line for a person."""
        return (
            f"kinematic replay: {self.mujoco_distance_cm.shape[0]} samples, contacts at "
            f"{self.mujoco_contact_samples.size} (MuJoCo) and "
            f"{self.geometric_contact_samples.size} (geometric) samples, "
            f"{self.disagreements.size} disagreements outside +-{self.tolerance_cm:g} cm, "
            f"largest clearance difference {self.max_clearance_difference_cm:.2e} cm"
        )


def kinematic_replay(arm_model: ArmModel, scenario: Scenario, q: FloatArray) -> KinematicReport:
    """Pose the model at every sample and collect MuJoCo's contacts and signed distances.

    Args:
        arm_model: the scenario's compiled model.
        scenario: the same scenario, for the geometric side.
        q: joint angles, shape (N, 2) [rad].
    """
    q = np.asarray(q, dtype=float)
    m = arm_model.model
    d = mujoco.MjData(m)
    n, n_obs = q.shape[0], len(arm_model.obstacle_geoms)
    # Map MuJoCo geom ids to (link, obstacle) indices of the report.
    link_of = np.full(m.ngeom, -1)
    obstacle_of = np.full(m.ngeom, -1)
    link_of[list(arm_model.link_geoms)] = [0, 1]
    obstacle_of[list(arm_model.obstacle_geoms)] = np.arange(n_obs)
    threshold_m = -arm_model.radius_offset_cm / CM_PER_M
    distance = np.empty((n, m.nsensordata))
    contact = np.zeros((n, 2, n_obs), dtype=bool)
    kinematics, collision, sensors = mujoco.mj_kinematics, mujoco.mj_collision, mujoco.mj_sensorPos
    qpos, sensordata = d.qpos, d.sensordata
    for i, pose in enumerate(q):
        qpos[:] = pose
        kinematics(m, d)
        collision(m, d)
        sensors(m, d)
        distance[i] = sensordata
        if d.ncon:
            con = d.contact
            g = con.geom
            link = np.maximum(link_of[g[:, 0]], link_of[g[:, 1]])
            ob = np.maximum(obstacle_of[g[:, 0]], obstacle_of[g[:, 1]])
            hit = (link >= 0) & (ob >= 0) & (con.dist < threshold_m)
            contact[i, link[hit], ob[hit]] = True
    link1, link2 = link_clearance(scenario.arm, scenario.obstacles, q)
    return KinematicReport(
        mujoco_distance_cm=distance[:, : 2 * n_obs].reshape(n, 2, n_obs) * CM_PER_M
        + arm_model.radius_offset_cm,
        geometric_clearance_cm=np.stack([link1, link2], axis=1),
        mujoco_contact=contact,
    )


@dataclass(frozen=True)
class DynamicReport:
    """The trajectory tracked under physics by the joint actuators.

    Attributes:
        time_s: simulation times, shape (K,) [s].
        q_rad: simulated joint angles, shape (K, 2) [rad].
        q_ref_rad: commanded joint angles, shape (K, 2) [rad].
        torque_nm: actuator torques, shape (K, 2) [N m].
        torque_limit_nm: each actuator's force limit, shape (2,) [N m].
        error_limit_mrad: the tracking error beyond which the trajectory is refused [mrad].
    """

    time_s: FloatArray
    q_rad: FloatArray
    q_ref_rad: FloatArray
    torque_nm: FloatArray
    torque_limit_nm: FloatArray
    error_limit_mrad: float = FULL_STEP_MRAD

    @property
    def max_tracking_error_mrad(self) -> FloatArray:
        """Largest |q - q_ref| per joint, shape (2,) [mrad]."""
        return np.abs(self.q_rad - self.q_ref_rad).max(axis=0) * 1e3

    @property
    def peak_torque_nm(self) -> FloatArray:
        """Largest |torque| per joint, shape (2,) [N m]."""
        return np.abs(self.torque_nm).max(axis=0)

    @property
    def saturated(self) -> BoolArray:
        """Whether each joint's actuator hit its force limit at some step, shape (2,)."""
        return self.peak_torque_nm >= self.torque_limit_nm * (1.0 - 1e-9)

    @property
    def followable(self) -> bool:
        """The motors followed: never at their torque limit, never a full step behind."""
        return bool(
            not self.saturated.any()
            and np.all(self.max_tracking_error_mrad < self.error_limit_mrad)
        )

    def summary(self) -> str:
        """One line for a person."""
        err = self.max_tracking_error_mrad
        peak = self.peak_torque_nm
        lim = self.torque_limit_nm
        verdict = "followable" if self.followable else "NOT followable by these motors"
        return (
            f"dynamic replay: tracking error {err[0]:.2f} / {err[1]:.2f} mrad, peak torque "
            f"{peak[0]:.3f} / {peak[1]:.3f} N m of {lim[0]:g} / {lim[1]:g} (shoulder / elbow): "
            f"{verdict}"
        )


def dynamic_replay(arm_model: ArmModel, trajectory: Trajectory) -> DynamicReport:
    """Track the trajectory with the model's position actuators under physics.

    Each actuator is a PD servo (kp, kv); commanding q_ref + (kv / kp) qd_ref cancels the
    servo's velocity lag, so what remains is the error of accelerating the links.
    The simulation runs SETTLE_S past the end of the trajectory.
    """
    m = arm_model.model
    d = mujoco.MjData(m)
    t_ref, q_ref = trajectory.time_s, trajectory.q_rad
    qd_ref = np.gradient(q_ref, t_ref, axis=0)
    kp = m.actuator_gainprm[:2, 0].copy()
    kv = -m.actuator_biasprm[:2, 2].copy()
    lead = kv / kp
    dt = m.opt.timestep
    steps = math.ceil((t_ref[-1] + SETTLE_S) / dt)
    times = np.arange(1, steps + 1) * dt
    ref = np.column_stack([np.interp(times, t_ref, q_ref[:, j]) for j in range(2)])
    ref_v = np.column_stack([np.interp(times, t_ref, qd_ref[:, j]) for j in range(2)])
    command = ref + lead * ref_v
    d.qpos[:2] = q_ref[0]
    d.ctrl[:2] = q_ref[0]
    mujoco.mj_forward(m, d)
    q_sim = np.empty((steps, 2))
    torque = np.empty((steps, 2))
    for k in range(steps):
        d.ctrl[:2] = command[k]
        mujoco.mj_step(m, d)
        q_sim[k] = d.qpos[:2]
        torque[k] = d.actuator_force[:2]
    return DynamicReport(
        time_s=times,
        q_rad=q_sim,
        q_ref_rad=ref,
        torque_nm=torque,
        torque_limit_nm=np.abs(m.actuator_forcerange[:2, 1]).copy(),
    )


def load_replay_inputs(path: str | Path) -> tuple[Trajectory, Scenario, ArmModel]:
    """Read a trajectory file, the scenario it was planned from, and build its model.

    Raises:
        TrajectoryFileError: the file is not a trajectory of ours, its scenario file is
            missing or changed since, or its joint angles leave the model's limits.
        ScenarioError: the scenario file is invalid.
        ModelError: the model does not compile.
    """
    path = Path(path)
    trajectory = load_trajectory(path)
    scenario = trajectory_scenario(path, trajectory)
    arm_model = build_model(scenario)
    lo = arm_model.model.jnt_range[:2, 0]
    hi = arm_model.model.jnt_range[:2, 1]
    outside = (trajectory.q_rad < lo - 1e-9) | (trajectory.q_rad > hi + 1e-9)
    if outside.any():
        i, j = (int(v) for v in np.argwhere(outside)[0])
        joint = ("shoulder", "elbow")[j]
        raise TrajectoryFileError(
            path,
            "q_rad",
            f"sample {i}: {joint} angle {trajectory.q_rad[i, j]:.4f} rad is outside the model's "
            f"range [{lo[j]:.4f}, {hi[j]:.4f}]",
        )
    return trajectory, scenario, arm_model

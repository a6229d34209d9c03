"""The MuJoCo model of a scenario: models/scene.xml plus its obstacles, built with MjSpec.

This module is the one boundary between the harness's cm and MuJoCo's metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from harness.core.drive import DEFAULT_HARDWARE, Drive, load_drive
from harness.core.dynamics import ArmDynamics, mass_matrix
from harness.core.errors import HarnessError
from harness.core.geometry import Circle, Obstacle
from harness.core.scenario import Scenario
from harness.core.units import CM_PER_M

__all__ = [
    "CM_PER_M",
    "ArmModel",
    "ModelError",
    "arm_dynamics",
    "build_model",
    "mujoco_link_distance",
]

MODELS = Path(__file__).resolve().parents[2] / "models"
# MuJoCo has no zero-radius capsule: the paper's line links get this radius, and the
# distances MuJoCo reports are corrected by it.
MIN_LINK_RADIUS_M = 0.0005
OBSTACLE_HALF_HEIGHT_M = 0.2  # tall, so that a penetration escapes sideways, never vertically
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 1, 2
SENSOR_CUTOFF_M = 1.0  # distances beyond 1 m read as 1 m; the workspace is 1 m across


class ModelError(HarnessError):
    """The MuJoCo model does not compile; the message is MuJoCo's, with the file name."""


@dataclass(frozen=True)
class ArmModel:
    """A compiled MuJoCo model of one scenario.

    Attributes:
        model: the compiled model.
        link_geoms: geom ids of the collision capsules of link 1 and link 2.
        obstacle_geoms: geom id of each obstacle, in the scenario's order.
        radius_offset_cm: MuJoCo capsule radius minus the scenario's link radius [cm]; add it
            to MuJoCo's distances to compare them with the geometric clearance.
    """

    model: mujoco.MjModel
    link_geoms: tuple[int, int]
    obstacle_geoms: tuple[int, ...]
    radius_offset_cm: float


def _add_obstacle(spec: mujoco.MjSpec, index: int, obstacle: Obstacle) -> None:
    name = f"obstacle{index + 1}"
    common = {
        "name": name,
        "contype": OBSTACLE_CONTYPE,
        "conaffinity": OBSTACLE_CONAFFINITY,
        "rgba": [0.3, 0.33, 0.4, 1.0],
    }
    h = OBSTACLE_HALF_HEIGHT_M
    primitive = obstacle.primitive
    if isinstance(primitive, Circle):
        cx, cy = (v / CM_PER_M for v in primitive.center)
        spec.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[primitive.radius / CM_PER_M, h, 0.0],
            pos=[cx, cy, 0.0],
            **common,
        )
    else:
        # A rectangle is a prism too: MuJoCo's dedicated box-capsule collider reports a
        # penetration depth that is not the shortest way out (seen up to 5 cm off), the
        # general convex one agrees with the geometric analysis.
        v = np.asarray(primitive.vertices) / CM_PER_M
        prism = np.concatenate(
            [np.column_stack([v, np.full(len(v), -h)]), np.column_stack([v, np.full(len(v), h)])]
        )
        spec.add_mesh(name=f"{name}_prism", uservert=prism.ravel().tolist())
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_prism", **common)


#: A link's inertia about its own axis, as a fraction of that about the vertical: a slender
#: link's. Nothing in the plane depends on it; MuJoCo needs a positive value.
AXIAL_INERTIA_FRACTION = 0.03


def _apply_drive(spec: mujoco.MjSpec, drive: Drive, l1_m: float) -> None:
    """Set the links' masses, the joints' rotor inertia and friction, and the stand-in
    servos' limits and gains from the hardware record: the one source of these numbers for
    MuJoCo and for the torque check (the XML's values are placeholders).

    Each servo's force limit is the joint's holding torque; its stiffness that of a hybrid
    stepper near rest, N G^2 T_hold for N rotor teeth and ratio G; its damping about critical
    for the joint's largest inertia.
    """
    for name, link in zip(("link1", "link2"), drive.links, strict=True):
        body = spec.body(name)
        body.mass = link.mass_kg
        body.ipos = [link.com_m, 0.0, 0.0]
        body.inertia = [AXIAL_INERTIA_FRACTION * link.inertia_kgm2, *(2 * [link.inertia_kgm2])]
    dyn = drive.dynamics(l1_m)
    largest = mass_matrix(dyn, np.zeros((1, 2)))[0].diagonal()  # elbow straight: the largest
    for k, (name, joint) in enumerate(zip(("shoulder", "elbow"), drive.joints, strict=True)):
        hinge = spec.joint(name)
        hinge.armature = joint.reflected_inertia_kgm2
        hinge.damping = [joint.damping_nms, 0.0, 0.0]
        hinge.frictionloss = joint.coulomb_nm
        servo = spec.actuator(name)
        kp = joint.motor.rotor_teeth * joint.gear_ratio * joint.holding_torque_nm
        kv = 2.0 * math.sqrt(kp * float(largest[k]))
        servo.gainprm = [kp, *servo.gainprm[1:]]
        servo.biasprm = [0.0, -kp, -kv, *servo.biasprm[3:]]
        servo.forcerange = [-joint.holding_torque_nm, joint.holding_torque_nm]


def build_model(
    scenario: Scenario, *, scene: Path = MODELS / "scene.xml", drive: Drive | None = None
) -> ArmModel:
    """Compile ``scene`` with the scenario's link lengths, radius, joint limits and obstacles,
    and the masses, rotor inertias, friction and motor limits of ``drive`` (the scenario's
    hardware record when None, else the shipped ``hw/steppers.toml``).

    Raises:
        ModelError: MuJoCo cannot read or compile the model.
    """
    try:
        spec = mujoco.MjSpec.from_file(str(scene))
    except ValueError as e:
        raise ModelError(f"{scene}: {e}") from None
    arm = scenario.arm
    l1, l2 = (v / CM_PER_M for v in arm.link_lengths)
    radius = max(arm.link_radius / CM_PER_M, MIN_LINK_RADIUS_M)
    for name, length in (("link1", l1), ("link2", l2)):
        for geom in (spec.geom(name), spec.geom(f"{name}_visual")):
            geom.fromto = [0.0, 0.0, 0.0, length, 0.0, 0.0]
            geom.size = [radius if geom.name == name else max(radius, 0.008), 0.0, 0.0]
    spec.body("link2").pos = [l1, 0.0, 0.0]
    spec.site("tool").pos = [l2, 0.0, 0.0]
    spec.joint("shoulder").range = list(arm.shoulder_limits)
    spec.joint("elbow").range = list(arm.elbow_limits)
    drive = drive or scenario.drive or load_drive(DEFAULT_HARDWARE)
    _apply_drive(spec, drive, l1)
    for i, obstacle in enumerate(scenario.obstacles):
        _add_obstacle(spec, i, obstacle)
    # One signed-distance sensor per link-obstacle pair: mj_sensorPos evaluates them all in
    # one call, about twice as fast as calling mj_geomDistance pair by pair from Python.
    for link in ("link1", "link2"):
        for i in range(len(scenario.obstacles)):
            spec.add_sensor(
                name=f"{link}_obstacle{i + 1}",
                type=mujoco.mjtSensor.mjSENS_GEOMDIST,
                objtype=mujoco.mjtObj.mjOBJ_GEOM,
                objname=link,
                reftype=mujoco.mjtObj.mjOBJ_GEOM,
                refname=f"obstacle{i + 1}",
                cutoff=SENSOR_CUTOFF_M,
            )
    try:
        model = spec.compile()
    except ValueError as e:
        raise ModelError(f"{scene}: {e}") from None
    return ArmModel(
        model=model,
        link_geoms=(model.geom("link1").id, model.geom("link2").id),
        obstacle_geoms=tuple(
            model.geom(f"obstacle{i + 1}").id for i in range(len(scenario.obstacles))
        ),
        radius_offset_cm=radius * CM_PER_M - arm.link_radius,
    )


def mujoco_link_distance(arm_model: ArmModel, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """MuJoCo's signed distance of each link to each obstacle at joint poses ``q``.

    Args:
        arm_model: the compiled scenario.
        q: joint angles, shape (N, 2) [rad].

    Returns:
        Shape (N, 2, M) [cm], corrected by ``radius_offset_cm`` so that it compares with
        :func:`harness.core.collision.link_clearance`.
    """
    m = arm_model.model
    d = mujoco.MjData(m)
    q = np.asarray(q, dtype=float)
    n_obs = len(arm_model.obstacle_geoms)
    out = np.empty((q.shape[0], 2 * n_obs))
    for i, pose in enumerate(q):
        d.qpos[:2] = pose
        mujoco.mj_kinematics(m, d)
        mujoco.mj_sensorPos(m, d)
        out[i] = d.sensordata[: 2 * n_obs]
    return out.reshape(-1, 2, n_obs) * CM_PER_M + arm_model.radius_offset_cm


def arm_dynamics(model: mujoco.MjModel) -> ArmDynamics:
    """The links' and joints' dynamic parameters as the MuJoCo model holds them (its bodies
    ``link1`` and ``link2`` and its two hinges), in SI units: one source, the model file, for
    MuJoCo and for :func:`harness.core.dynamics.inverse_dynamics`.

    Raises:
        ModelError: a body is missing, or a link's centre of mass is off its axis or its
            principal axes are not the body's (the planar formulas assume both).
    """
    ids = []
    for name in ("link1", "link2"):
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if i < 0:
            raise ModelError(f"the MuJoCo model has no body {name!r}")
        ids.append(i)
    link1, link2 = ids
    if not np.allclose(model.body_iquat[ids], [1.0, 0.0, 0.0, 0.0]) or not np.allclose(
        model.body_ipos[ids, 1:], 0.0
    ):
        raise ModelError(
            "each link's centre of mass must lie on its axis, with body-aligned inertia"
        )
    return ArmDynamics(
        l1_m=float(model.body_pos[link2][0]),
        m1_kg=float(model.body_mass[link1]),
        m2_kg=float(model.body_mass[link2]),
        c1_m=float(model.body_ipos[link1][0]),
        c2_m=float(model.body_ipos[link2][0]),
        i1_kgm2=float(model.body_inertia[link1][2]),
        i2_kgm2=float(model.body_inertia[link2][2]),
        armature_kgm2=(float(model.dof_armature[0]), float(model.dof_armature[1])),
        damping_nms=(float(model.dof_damping[0]), float(model.dof_damping[1])),
        coulomb_nm=(float(model.dof_frictionloss[0]), float(model.dof_frictionloss[1])),
    )

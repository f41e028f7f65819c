"""Unitree G1 (29 DoF) with two Inspire hands, assembled with ``mujoco.MjSpec``.

Base model: ``mjlab/asset_zoo/robots/unitree_g1/xmls/g1.xml`` from the mjlab
1.6.0 wheel (located with ``models.assets``, never imported). Changes:

* On each ``*_wrist_yaw_link`` the rubber-hand visual, the ``*_hand_collision``
  capsule and the ``*_palm`` site (all for the rubber hand) are removed.
* That link's inertial lumps link and rubber hand in the MJCF (0.254576 kg,
  CoM 7.1 cm out along x, i.e. mostly hand). The rubber hand is subtracted
  using Unitree's own split of the same part (``g1_29dof_rev_1_0.urdf``, link
  ``*_rubber_hand``: 0.170 kg, CoM (0.0536, -0.0030 left / +0.0030 right,
  0.0022) m in its frame at (0.0415, +0.003 left / -0.003 right, 0), full
  inertia tensor): masses and first moments subtract directly; the inertia
  tensors are shifted to the link origin (parallel-axis theorem), subtracted,
  shifted back to the new CoM and diagonalised. The bare link is 0.084576 kg
  with CoM (0.0220, +0.0005 left / -0.0005 right, 0.0005) m, which matches
  Unitree's bare ``wrist_yaw_link`` (0.08457647 kg) to the published digits
  and checks the subtraction. (The ~0.25 kg often quoted is the lumped link;
  the rubber hand itself is 0.170 kg.)
* An Inspire hand (``models.robot.inspire_hand``) is attached to each wrist with
  ``attach_body`` at Unitree's published mount: 0.0415 m along the link's x,
  rpy (pi, 0, -pi/2) right and (0, 0, pi/2) left, prefixes ``right_hand_`` and
  ``left_hand_``.
* Joint armature and 41 position actuators (``names.ACTUATORS`` order) from
  ``models.robot.actuators`` and the hand config; collision bits and contact
  parameters from ``models.physics``; solver options from ``PhysicsConfig``.
* Soles (``RobotConfig.feet``): the MJCF's seven 1 cm capsules per foot
  (``"capsules"``) touch a flat floor along their whole length, 14 contacts
  per foot; ``"spheres"`` (default) replaces them by four 1 cm spheres per
  foot at ``SOLE_SPHERES``, the corners of the capsules' contact area, with
  the same sole height (sphere centres at the capsule axes' z = -0.025 m,
  bottom at -0.035 m in ``*_ankle_roll_link``) and the same foot role, so a
  flat foot gets 4 contacts spanning the same support rectangle.
* Self-collision pairs that can never touch (``models.robot.self_collision``)
  are excluded when ``RobotConfig.prune_self_collision`` (default).
* The MJCF's IMU sensors (gyro, velocimeter, accelerometer, up vector, root
  angular momentum) are dropped unless ``RobotConfig.imu``: nothing reads
  them, and the accelerometer makes MuJoCo run ``mj_rnePostConstraint`` at
  every step.

``RobotConfig.legacy()`` reproduces the model before these choices (capsule
soles, all pairs, IMU sensors, ``PhysicsConfig.legacy()``).

Planning model (``RobotConfig.planning(finger_pose)``): the same body,
body actuators and contact model, with both hands' fingers welded
(``HandConfig.welded``) at ``finger_pose`` (12 actuated values,
``names.HAND_ACTUATED`` order; default open): each hand is one rigid body
(``{side}_hand_palm``) with the fingers' geoms, sites and mass, and there
are no finger joints, coupling equalities or finger actuators. So ``qpos``
is the pelvis pose and the 29 ``names.BODY_JOINTS`` (a reference's ``qpos``
layout), ``qvel`` 6 + 29, ``ctrl`` the 29 body targets. The constraint
Jacobian is sparse (``PhysicsConfig.jacobian``; MuJoCo's automatic choice
would be dense below 60 dofs, which made the elliptic-cone Hessian updates
dominate the step). It is for phases without expected hand contact (a
sampling planner's walk-up rollouts); whatever it plans is re-checked on the
full model. Its physics is ``PhysicsConfig.planning()``: 10 ms steps, 2 per
control step (the full model takes 4 of 5 ms), contact and equality time
constants 0.02 s; what a rollout costs is per simulated second, and over
0.8 s of a walk-up under PD its pelvis stays within 1 cm of the full model's.
Another finger pose is another model (build and compile: ~0.5 s).

World frame z-up, metres; the robot faces +x at the home pose.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from typing import Final, Literal

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from models import assets
from models.physics import GeomRole, PhysicsConfig, apply_contact, apply_options
from models.robot import names
from models.robot.actuators import GainConfig, body_drives
from models.robot.inspire_hand import ACTUATED_RANGES, HandConfig, build_hand, quat_from_rpy
from models.robot.self_collision import BODY_EXCLUDES
from spatial.transforms import mat_to_quat, quat_to_mat

__all__ = ["RobotConfig", "build_robot", "home_qpos", "home_ctrl_targets", "HAND_MOUNT",
           "HOME_POSE", "SOLE_SPHERES", "SOLE_SPHERE_RADIUS", "SOLE_Z", "wrist_link_inertial"]

#: Hand mount on ``{side}_wrist_yaw_link``: position (m) and URDF rpy (rad).
HAND_MOUNT: Final = {
    "right": ((0.0415, 0.0, 0.0), (np.pi, 0.0, -np.pi / 2)),
    "left": ((0.0415, 0.0, 0.0), (0.0, 0.0, np.pi / 2)),
}

#: mjlab's G1 home keyframe: pelvis height (m) and non-zero joint angles (rad).
HOME_POSE: Final = {
    "pelvis_height": 0.783675,
    "joints": {
        "left_hip_pitch_joint": -0.1,
        "right_hip_pitch_joint": -0.1,
        "left_knee_joint": 0.3,
        "right_knee_joint": 0.3,
        "left_ankle_pitch_joint": -0.2,
        "right_ankle_pitch_joint": -0.2,
        "left_shoulder_pitch_joint": 0.2,
        "right_shoulder_pitch_joint": 0.2,
        "left_elbow_joint": 1.28,
        "right_elbow_joint": 1.28,
        "left_shoulder_roll_joint": 0.2,
        "right_shoulder_roll_joint": -0.2,
    },
}

# Unitree g1_29dof_rev_1_0.urdf, link "{side}_rubber_hand" (mass kg, CoM m, inertia kg m^2).
_RUBBER_HAND_MASS: Final = 0.170
_RUBBER_HAND_ORIGIN_Y: Final = 0.003  # joint origin (0.0415, +-0.003, 0); + for left
_RUBBER_HAND_COM: Final = (0.05361310808, -0.00295905240, 0.00215413091)  # left; y flips for right
_RUBBER_HAND_INERTIA: Final = (  # left: ixx iyy izz ixy ixz iyz; ixy and iyz flip sign for right
    0.00010099485234748, 0.00028135871571621, 0.00021894770413514,
    0.00003618590790516, -0.00000074301518642, 0.00000330189743286,
)

_FOOT_RE: Final = re.compile(r"^(left|right)_foot[1-7]_collision$")

#: Sole sphere centres (x, y) in ``{side}_ankle_roll_link`` (m), the same for both feet: the corners of the
#: MJCF capsules' contact area (capsule axes span x -0.054..0.132, y -0.027..0.026; at the heel and the toe
#: the outer capsules end at |y| = 0.018).
SOLE_SPHERES: Final = ((-0.05, -0.022), (-0.05, 0.022), (0.125, -0.022), (0.125, 0.022))
SOLE_SPHERE_RADIUS: Final = 0.01
SOLE_Z: Final = -0.025  # centre height of the sole capsules / spheres in the ankle-roll frame (m)

FeetModel = Literal["spheres", "capsules"]


@dataclass(frozen=True)
class RobotConfig:
    """How to build the robot: physics options, body gains, hand dynamics, sole and collision model.

    ``feet``: ``"spheres"`` or ``"capsules"`` (module docstring).
    ``prune_self_collision``: exclude the pairs of ``models.robot.self_collision``.
    ``imu``: keep the MJCF's IMU sensors. ``finger_pose``: weld the fingers at
    these 12 actuated values (``names.HAND_ACTUATED`` order, rad): the planning
    model; ``None``: actuated fingers.
    """

    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    gains: GainConfig = field(default_factory=GainConfig)
    hand: HandConfig | None = None  # None: HandConfig with this config's physics
    feet: FeetModel = "spheres"
    prune_self_collision: bool = True
    imu: bool = False
    finger_pose: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.feet not in ("spheres", "capsules"):
            raise ValueError(f"RobotConfig.feet must be 'spheres' or 'capsules', got {self.feet!r}")
        if self.finger_pose is not None and len(self.finger_pose) != len(names.HAND_ACTUATED):
            raise ValueError(f"RobotConfig.finger_pose: {len(self.finger_pose)} values, want "
                             f"{len(names.HAND_ACTUATED)} (names.HAND_ACTUATED order, rad)")

    @property
    def welded(self) -> bool:
        """Whether this is the planning model (fingers welded, no finger joints)."""
        return self.finger_pose is not None

    def hand_config(self, side: str | None = None) -> HandConfig:
        """The hand config of ``side``, sharing ``physics`` unless given explicitly; welded in the planning model."""
        h = self.hand if self.hand is not None else HandConfig(physics=self.physics,
                                                               prune_pairs=self.prune_self_collision)
        if self.finger_pose is not None and side is not None:
            k = names.SIDES.index(side) * len(ACTUATED_RANGES)
            h = replace(h, welded=tuple(self.finger_pose[k:k + len(ACTUATED_RANGES)]))
        return h

    @classmethod
    def kinematic(cls) -> RobotConfig:
        """The kinematic stages' robot: the MJCF's full sole geometry (seven capsules per foot), so that
        non-penetration rows and sole measurements see the whole sole, not the simulation's four contact
        spheres (same sole height; the physics options do not matter to kinematics)."""
        return cls(feet="capsules")

    @classmethod
    def legacy(cls) -> RobotConfig:
        """The model before the lean contact model: capsule soles, every self pair, IMU sensors,
        ``PhysicsConfig.legacy()``."""
        physics = PhysicsConfig.legacy()
        return cls(physics=physics, hand=HandConfig(physics=physics, prune_pairs=False), feet="capsules",
                   prune_self_collision=False, imu=True)

    @classmethod
    def planning(cls, finger_pose: ArrayLike | None = None, **kw) -> RobotConfig:
        """The planning model: fingers welded at ``finger_pose`` (12 actuated values; default open) and
        ``PhysicsConfig.planning()`` (10 ms steps) unless ``physics`` is given."""
        pose = np.zeros(len(names.HAND_ACTUATED)) if finger_pose is None else np.asarray(finger_pose, float)
        lo = np.array([r[0] for r in ACTUATED_RANGES] * 2)
        hi = np.array([r[1] for r in ACTUATED_RANGES] * 2)
        if pose.shape != lo.shape or np.any(pose < lo - 1e-9) or np.any(pose > hi + 1e-9):
            raise ValueError(f"finger_pose must be {lo.size} values within the finger ranges, got {pose.tolist()}")
        kw.setdefault("physics", PhysicsConfig.planning())
        return cls(finger_pose=tuple(float(x) for x in pose), **kw)


def _shift(inertia: NDArray[np.float64], mass: float, r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Parallel-axis theorem: inertia about the CoM -> about a point at -r from the CoM."""
    return inertia + mass * (float(r @ r) * np.eye(3) - np.outer(r, r))


def _full(ixx: float, iyy: float, izz: float, ixy: float, ixz: float, iyz: float) -> NDArray[np.float64]:
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def wrist_link_inertial(
    side: str, mass: float, ipos: ArrayLike, iquat: ArrayLike, diaginertia: ArrayLike
) -> tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Subtract the rubber hand from a lumped ``wrist_yaw_link`` inertial.

    Inputs are the MJCF values (kg, m, wxyz, kg m^2, principal axes); returns
    ``(mass, ipos, iquat, diaginertia)`` of the bare link in the same form.
    """
    sign = 1.0 if side == "left" else -1.0
    c = np.asarray(ipos, dtype=np.float64)
    r_mat = quat_to_mat(np.asarray(iquat, dtype=np.float64))
    i_total = r_mat @ np.diag(np.asarray(diaginertia, dtype=np.float64)) @ r_mat.T
    ixx, iyy, izz, ixy, ixz, iyz = _RUBBER_HAND_INERTIA
    i_rubber = _full(ixx, iyy, izz, sign * ixy, ixz, sign * iyz)
    com = np.asarray(_RUBBER_HAND_COM) * np.array([1.0, sign, 1.0])
    c_rubber = np.array([0.0415, sign * _RUBBER_HAND_ORIGIN_Y, 0.0]) + com
    m_bare = mass - _RUBBER_HAND_MASS
    c_bare = (mass * c - _RUBBER_HAND_MASS * c_rubber) / m_bare
    i_origin = _shift(i_total, mass, c) - _shift(i_rubber, _RUBBER_HAND_MASS, c_rubber)
    i_bare = i_origin - m_bare * (float(c_bare @ c_bare) * np.eye(3) - np.outer(c_bare, c_bare))
    evals, evecs = np.linalg.eigh(i_bare)
    if evals.min() <= 0:
        raise ValueError("rubber-hand subtraction left a non-positive inertia")
    if np.linalg.det(evecs) < 0:
        evecs[:, 0] *= -1.0
    return m_bare, c_bare, mat_to_quat(evecs), evals


def _strip_rubber_hand(spec: mujoco.MjSpec, side: str) -> None:
    wrist = spec.body(f"{side}_wrist_yaw_link")
    for g in list(wrist.geoms):
        if g.name == f"{side}_hand_collision" or g.meshname == f"{side}_rubber_hand":
            spec.delete(g)
    for s in list(wrist.sites):
        if s.name == f"{side}_palm":
            spec.delete(s)
    spec.delete(spec.mesh(f"{side}_rubber_hand"))
    m, c, q, d = wrist_link_inertial(side, wrist.mass, wrist.ipos, wrist.iquat, wrist.inertia)
    wrist.mass, wrist.ipos, wrist.iquat, wrist.inertia = m, c, q, d
    wrist.explicitinertial = True


def _add_position_actuator(spec: mujoco.MjSpec, joint: mujoco.MjsJoint, kp: float, kd: float, effort: float) -> None:
    a = spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.set_to_position(kp=kp, kv=kd)
    a.ctrlrange = list(joint.range)
    a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    a.forcerange = [-effort, effort]
    a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def _sphere_soles(spec: mujoco.MjSpec, physics: PhysicsConfig) -> None:
    """Replace each foot's seven sole capsules by the four ``SOLE_SPHERES`` (massless, foot role)."""
    for side in names.SIDES:
        body = spec.body(f"{side}_ankle_roll_link")
        for g in list(body.geoms):
            if _FOOT_RE.match(g.name or ""):
                spec.delete(g)
        for k, (x, y) in enumerate(SOLE_SPHERES):
            g = body.add_geom(name=f"{side}_foot{k + 1}_collision", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                              size=[SOLE_SPHERE_RADIUS, 0, 0], pos=[x, y, SOLE_Z], group=3,
                              rgba=[0.2, 0.6, 0.2, 0.3])
            apply_contact(g, GeomRole.FOOT, physics)
            g.density = 0.0


def _drop_imu(spec: mujoco.MjSpec) -> None:
    for s in list(spec.sensors):
        spec.delete(s)


def build_robot(cfg: RobotConfig | None = None) -> mujoco.MjSpec:
    """Build the G1 + two Inspire hands spec (uncompiled; ``scene.build`` adds world and object).

    The free joint ``floating_base_joint`` roots the pelvis. Mesh paths are
    absolute, so the spec can be written anywhere with ``to_xml``. With
    ``cfg.welded`` (the planning model) the fingers have no joints and no
    actuators (module docstring).
    """
    cfg = cfg or RobotConfig()
    xml = assets.g1_mjcf()
    spec = mujoco.MjSpec.from_file(str(xml))
    spec.meshdir = str(xml.parent / "assets")
    spec.modelname = "g1_29dof_inspire" if not cfg.welded else "g1_29dof_inspire_planning"
    apply_options(spec, cfg.physics)
    if not cfg.imu:
        _drop_imu(spec)

    for g in spec.geoms:
        if g.name.endswith("_collision"):
            apply_contact(g, GeomRole.FOOT if _FOOT_RE.match(g.name) else GeomRole.BODY, cfg.physics)
        else:
            apply_contact(g, GeomRole.VISUAL, cfg.physics)
    if cfg.feet == "spheres":
        _sphere_soles(spec, cfg.physics)
    if cfg.prune_self_collision:
        for p in BODY_EXCLUDES:
            for b1, b2 in sorted({(p.body1.format(side=s), p.body2.format(side=s)) for s in names.SIDES}):
                spec.add_exclude(bodyname1=b1, bodyname2=b2)

    for side in names.SIDES:
        _strip_rubber_hand(spec, side)
        pos, rpy = HAND_MOUNT[side]
        frame = spec.body(f"{side}_wrist_yaw_link").add_frame(pos=list(pos), quat=quat_from_rpy(rpy))
        hand = build_hand(side, cfg.hand_config(side))
        frame.attach_body(hand.body("palm"), names.hand_prefix(side), "")

    for drive in body_drives(cfg.gains):
        j = spec.joint(drive.joint)
        j.armature = drive.armature
        _add_position_actuator(spec, j, drive.kp, drive.kd, drive.effort)
    if not cfg.welded:
        hand_cfg = cfg.hand_config()
        for jname in names.HAND_ACTUATED:
            _add_position_actuator(spec, spec.joint(jname), hand_cfg.kp, hand_cfg.kd, hand_cfg.effort)
    return spec


def home_qpos(welded: bool = False) -> NDArray[np.float64]:
    """Robot qpos of the home pose: pelvis at the origin's xy, facing +x, hands open.

    ``names.NQ_ROBOT`` values; with ``welded`` the planning model's 36 (pelvis
    pose and ``names.BODY_JOINTS``).
    """
    q = np.zeros(names.NQ_ROBOT)
    q[2] = HOME_POSE["pelvis_height"]
    q[3] = 1.0
    for j, v in HOME_POSE["joints"].items():
        q[7 + names.ROBOT_JOINTS.index(j)] = v
    return np.r_[q[:7], q[list(names.BODY_QPOS_INDEX)]] if welded else q


def home_ctrl_targets(welded: bool = False) -> NDArray[np.float64]:
    """Actuator targets (rad) that hold the home pose: ``names.ACTUATORS`` order, or with ``welded`` the
    planning model's 29 ``names.BODY_JOINTS``."""
    q = home_qpos()
    acts = names.BODY_JOINTS if welded else names.ACTUATORS
    return np.array([q[7 + names.ROBOT_JOINTS.index(a)] for a in acts])

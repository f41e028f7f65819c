"""Physics hold check of a grasp pose: weld, squeeze, release, measure (MuJoCo).

The same trial logic as :func:`sim.squeeze.hold_trial`, applied to a pose from
a clip instead of a constructed squeeze: the robot is put at the pose (full
robot qpos, world frame) with the object at its clip pose, pelvis and torso are
welded to their pose (pinned: the free joint and the three waist joints are
reset every step, a rigid weld; the soft ``sim.scene`` torso anchor let a robot
hanging without a floor drift ~12 cm in 1 s at clip poses, and a PD-held waist
sags under the arms' load), the other joints are
PD-held to the pose's targets plus a squeeze, the object is made weightless (an applied force
cancels gravity, its velocity is damped) for ``settle`` s while the contacts
load, then released under gravity for ``duration`` s; motion is measured from
the release. Success: it moved less than ``max_move`` (m) and rotated less
than ``max_rot`` (rad). There is no floor and no table: only the hands can
carry the object.

Squeeze (as in ``sim.squeeze.squeeze_pose``): per arm whose hand is in
contact, ``ctrl_arm = q + Kp^-1 (tau_g + J^T (m g / 2 up) + J^T (F_sq u))``
with ``u`` the unit vector from the palm centre to the object centre
(horizontal), ``J`` the palm site's positional Jacobian (the weight term is
added at the release, when the weight arrives: added while the object is
weightless it would lift the object by the arms' compliance, ~7 cm, and the
release would then be measured as a drop); the actuated fingers
of that hand close by ``finger_squeeze`` rad beyond the pose (clipped to their
range).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from sim.robot import names
from sim.robot.inspire_hand import ACTUATED_RANGES
from sim.scene import Scene, build
from sim.transforms import quat_angle

__all__ = ["HoldConfig", "HoldOutcome", "build_scene", "hold_pose"]

F64 = NDArray[np.float64]
_ARM = {s: tuple(j for j in names.ARM_JOINTS if j.startswith(s)) for s in names.SIDES}


@dataclass(frozen=True)
class HoldConfig:
    """Squeeze force (N per palm), finger closure (rad), durations (s), success thresholds (m, rad)."""

    squeeze_n: float = 25.0
    finger_squeeze: float = 0.3
    settle: float = 0.3
    duration: float = 1.0
    max_move: float = 0.05
    max_rot: float = float(np.radians(15.0))


@dataclass(frozen=True)
class HoldOutcome:
    success: bool
    displacement: float
    rotation: float


def build_scene(obj: str) -> Scene:
    """Robot + free object, no floor and no table."""
    return build(object=obj, floor=False, table=False)


def hold_pose(scene: Scene, robot_qpos: F64, object_pose: F64, hands: tuple[bool, bool],
              cfg: HoldConfig | None = None) -> HoldOutcome:
    """One trial: ``robot_qpos (NQ_ROBOT,)``, ``object_pose (7,)`` pos + wxyz, ``hands`` = (left, right) squeeze."""
    cfg = cfg or HoldConfig()
    m = scene.model
    d = mujoco.MjData(m)
    adr = scene.object_qpos_adr
    d.qpos[: names.NQ_ROBOT] = robot_qpos
    d.qpos[adr : adr + 7] = object_pose
    mujoco.mj_forward(m, d)
    root = d.qpos[:7].copy()
    waist_q = np.array([m.jnt_qposadr[m.joint(j).id] for j in names.WAIST_JOINTS])
    waist_v = np.array([m.jnt_dofadr[m.joint(j).id] for j in names.WAIST_JOINTS])
    waist = d.qpos[waist_q].copy()

    def pin() -> None:  # pelvis and waist rigid: the torso is welded, as in sim.squeeze
        d.qpos[:7], d.qvel[:6] = root, 0.0
        d.qpos[waist_q], d.qvel[waist_v] = waist, 0.0
    ctrl = np.array([d.qpos[m.jnt_qposadr[m.joint(a).id]] for a in names.ACTUATORS])
    mass = float(m.body_subtreemass[scene.object_body_id])
    load = np.zeros_like(ctrl)  # the arms' share of the object's weight, added at the release
    jac = np.zeros((3, m.nv))
    centre = d.xpos[scene.object_body_id].copy()
    for side, on in zip(names.SIDES, hands):
        if not on:
            continue
        dofs = np.array([m.jnt_dofadr[m.joint(j).id] for j in _ARM[side]])
        acts = np.array([m.actuator(j).id for j in _ARM[side]])
        kp = m.actuator_gainprm[acts, 0]
        sid = m.site(names.hand_name(side, names.HAND_LOCAL_PALM_SITE)).id
        mujoco.mj_jacSite(m, d, jac, None, sid)
        jp = jac[:, dofs]
        u = centre - d.site_xpos[sid]
        u[2] = 0.0
        u /= max(np.linalg.norm(u), 1e-9)
        ctrl[acts] += (d.qfrc_bias[dofs] + jp.T @ (cfg.squeeze_n * u)) / kp
        load[acts] += jp.T @ np.array([0.0, 0.0, 0.5 * mass * 9.81]) / kp
        for j, (lo, hi) in zip(names.HAND_LOCAL_ACTUATED, ACTUATED_RANGES):
            i = names.ACTUATORS.index(names.hand_name(side, j))
            if j.startswith("thumb_proximal_yaw"):
                continue
            ctrl[i] = np.clip(ctrl[i] + cfg.finger_squeeze, lo, hi)
    d.ctrl[:] = ctrl
    dt = m.opt.timestep
    obj = scene.object_body_id
    vadr = int(m.jnt_dofadr[m.joint("object_free").id])
    d.xfrc_applied[obj, 2] = mass * 9.81  # weightless while the grip loads
    for _ in range(int(round(cfg.settle / dt))):
        mujoco.mj_step(m, d)
        pin()
        d.qvel[vadr : vadr + 6] *= 0.9  # damped: the object settles between the fingers
    d.xfrc_applied[obj] = 0.0  # release under gravity; the arms take up the weight
    d.ctrl[:] = ctrl + load
    p0, q0 = d.qpos[adr : adr + 3].copy(), d.qpos[adr + 3 : adr + 7].copy()
    for _ in range(int(round(cfg.duration / dt))):
        mujoco.mj_step(m, d)
        pin()
    disp = float(np.linalg.norm(d.qpos[adr : adr + 3] - p0))
    rot = float(quat_angle(q0, d.qpos[adr + 3 : adr + 7]))
    ok = bool(np.isfinite(disp) and disp < cfg.max_move and rot < cfg.max_rot)
    return HoldOutcome(ok, disp, rot)

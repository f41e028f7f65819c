"""Stage ``refine_hands`` (per clip): contact-aware arm + finger refinement with force closure.

Inputs: the ``retarget`` artifact (body qpos, object trajectory) and the ``load``
artifact (SMPL-H joints incl. fingers, contact labels, the captured object
trajectory) of one clip; where retarget lowered the object, the human joints
are moved with it (object frame of the captured pose to the world by the used one). Per frame
the 14 arm joints and the 12 actuated finger joints are refined by one casadi /
IPOPT NLP built once and warm-started frame to frame (:mod:`grasp.problem`):
fingertips onto the object-surface points nearest the human fingertips, the
palms flat onto the surface points nearest the human palms (a bimanual box lift
holds by its palms: fingertips alone cannot carry it),
differentiable Ferrari-Canny force closure, penetration, hand-hand/hand-torso
clearance, near the IK arm pose, smooth in time. **Pelvis pose, legs and waist
are the IK values, bit for bit.**

Output artifact (`schemas.refine_hands.RefinedHands`; world frame z up, metres, radians, quaternions w x y z):

===========================  ==================================================
``qpos (T, 36)``             root + ``names.BODY_JOINTS`` as in retarget, the 14
                             arm joints refined
``finger_actuated (T, 12)``  ``names.HAND_ACTUATED`` (what a controller drives)
``finger_qpos (T, 24)``      ``names.HAND_JOINTS``: actuated + coupled, derived
                             with ``inspire_hand.couple``
``robot_qpos (T, 60)``       the full robot qpos in ``names.ROBOT_JOINTS`` order
``tip_label (T, 10)``        fingertip contact labels (``names.FINGERTIP_SITES``)
``tip_target/tip_normal``    surface targets and outward normals (T, 10, 3)
``tip_pos (T, 10, 3)``       refined fingertip positions
``tip_sdf (T, 10)``          signed distance of each fingertip to the surface (m)
``qhat (T,)``                Q-hat at the solution; ``qhat_valid`` marks solved frames
``qfc_exact (T,)``           exact Q_FC on the subsample ``qfc_evaluated``
``status (T,)``              0 pass-through (no contact), 1 solved, 2 solver failed
                             (IK solution kept); attrs ``codes``
``wrist_shift (T, 2)``       refined vs IK wrist distance (m)
``object_pose (T, 7)``       the object trajectory, passed through from retarget
                             (pos m, wxyz)
``palm_label (T, 2)``        palm contact labels (left, right) and
``palm_target (T, 2, 3)``    palm-centre surface targets (m)
===========================  ==================================================

Drop-in for ``retarget`` downstream: ``qpos``, ``finger_qpos``, ``object_pose`` and
the attrs ``fps``, ``object`` (what ``stages.approach`` reads from its
``source_stage``) have retarget's names, shapes and meaning.

Table ``frames``: per-frame status, IPOPT return status and iterations, Q-hat,
Q_FC, tip distances. Table ``hold``: the physics hold trials
(``grasp.hold``: torso welded, joints PD-held to the pose with a 2 cm
squeeze along the surface normal at the palms, object released under gravity),
on the refined pose and, as the baseline, the IK pose, same trial.
Metrics: ``grasp.metrics.METRIC_KEYS``.
"""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
from pydantic import Field

from grasp.hold import HoldConfig, build_scene, hold_pose
from grasp.metrics import METRIC_KEYS, hold_frames, refine_metrics, wrist_shift
from grasp.problem import ProblemConfig
from grasp.refine import STATUS, RefineConfig, full_robot_qpos, refine_clip
from models import objects
from models.geometry import object_sdf
from models.robot import names
from models.robot.inspire_hand import couple
from pipeline.stage import Inputs, Metrics, StageError, StageParams
from pipeline.store import ArtifactWriter
from retarget.contacts import to_object_frame, to_world
from schemas import SchemaError
from schemas.clip import Clip
from schemas.refine_hands import RefinedHands
from schemas.retarget import Retargeted

__all__ = ["Params", "run", "HEADLINE", "SCHEMA"]

log = logging.getLogger(__name__)

HEADLINE = ("qfc_positive_frac", "tip_dist_mean_mm", "hold_rate", "fps")
SCHEMA = RefinedHands.SCHEMA


class Params(StageParams):
    la: float = Field(50.0, ge=0, description="fingertip-to-target weight (per m)")
    lq: float = Field(1.0, ge=0, description="force-closure weight")
    lp: float = Field(1000.0, ge=0, description="penetration weight (per m)")
    la_palm: float = Field(200.0, ge=0, description="palm-centre to the target's tangent plane weight (per m)")
    la_palm_t: float = Field(50.0, ge=0, description="palm-centre to its surface target weight (per m)")
    w_palm_n: float = Field(5.0, ge=0, description="palm normal against the surface normal weight")
    lc: float = Field(0.0, ge=0,
                      description="finger-capsule penetration weight (per m); 0: off (it costs tip accuracy)")
    w_arm: float = Field(1.0, ge=0, description="stay near the IK arm pose (per rad^2)")
    w_smooth: float = Field(2.0, ge=0, description="smoothness to the previous frame (per rad^2)")
    max_iter: int = Field(22, ge=1, description="IPOPT iterations per frame")
    exact_stride: int = Field(1, ge=1, description="exact Q_FC on every n-th contact frame")
    hold_frames: int = Field(20, ge=0, description="contact frames for the physics hold check (0: skip)")
    squeeze_depth: float = Field(0.02, ge=0,
                                 description="hold check: squeeze, palm target this far (m) into the surface")
    finger_squeeze: float = Field(0.3, ge=0, description="hold check: finger closure beyond the pose (rad)")


def _config(p: Params) -> RefineConfig:
    return RefineConfig(problem=ProblemConfig(la=p.la, lq=p.lq, lp=p.lp, la_palm=p.la_palm, la_palm_t=p.la_palm_t,
                                              w_palm_n=p.w_palm_n, lc=p.lc, w_arm=p.w_arm, w_smooth=p.w_smooth,
                                              max_iter=p.max_iter), exact_stride=p.exact_stride)


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    unit = inputs.unit.name
    rt, ld = inputs.one("retarget"), inputs.one("load")
    try:
        ik = Retargeted.read(rt, only=Retargeted.TRAJECTORY)
    except SchemaError as e:
        raise StageError(f"{unit}: retarget artifact: {e}") from e
    obj_name = str(ik.object)
    if obj_name not in objects.names():
        raise StageError(f"{unit}: object {obj_name!r} is not in the object library")
    qpos = np.asarray(ik.qpos, dtype=np.float64)
    fingers = np.asarray(ik.finger_qpos, dtype=np.float64)
    obj_pose = np.asarray(ik.object_pose, dtype=np.float64)
    try:
        human = Clip.read(ld, only=("joints", "contact", "object_pose"))
    except SchemaError as e:
        raise StageError(f"{unit}: load artifact: {e}") from e
    joints = np.asarray(human.joints, dtype=np.float64)
    captured = np.asarray(human.object_pose, dtype=np.float64)
    contact = np.asarray(human.contact)
    joint_names = tuple(human.joint_names)
    if not (qpos.shape[0] == joints.shape[0] == obj_pose.shape[0]):
        raise StageError(f"{unit}: frame counts differ (retarget {qpos.shape[0]}, load {joints.shape[0]})")
    if not np.all(np.isfinite(qpos)):
        raise StageError(f"{unit}: retarget qpos has non-finite values")
    if captured.shape != obj_pose.shape:
        raise StageError(f"{unit}: object poses differ in shape (retarget {obj_pose.shape}, load {captured.shape})")
    # the human's grasp is where it is on the object: where retarget lowered the object (its reach
    # adaptation), the human joints move with it, so the targets are the same points of the object
    joints = to_world(to_object_frame(joints, captured), obj_pose)
    obj = objects.get(obj_name)
    res = refine_clip(qpos, fingers, obj_pose, joints, contact, joint_names, obj, _config(params))

    n_arm = len(names.ARM_JOINTS)
    q_out = qpos.copy()
    arm_idx = [7 + names.BODY_JOINTS.index(j) for j in names.ARM_JOINTS]
    q_out[:, arm_idx] = res.x[:, :n_arm]
    act = res.x[:, n_arm:]
    robot_q = full_robot_qpos(qpos, res.x)
    robot_q_ik = full_robot_qpos(qpos, res.x_ik)
    lab = res.targets.label

    hold, hold_ik, rows = None, None, []
    if params.hold_frames > 0 and lab.any():
        scene = build_scene(obj_name)
        hcfg = HoldConfig(depth=params.squeeze_depth, finger_squeeze=params.finger_squeeze)
        sdf = object_sdf(obj)
        hold, hold_ik = [], []
        for t in hold_frames(lab, params.hold_frames):
            hands = (bool(lab[t, :5].any()), bool(lab[t, 5:].any()))
            a = hold_pose(scene, robot_q[t], obj_pose[t], hands, hcfg, sdf)
            b = hold_pose(scene, robot_q_ik[t], obj_pose[t], hands, hcfg, sdf)  # the same trial, IK pose
            hold.append(a.success), hold_ik.append(b.success)
            rows.append({"frame": int(t), "held": a.success, "move_m": a.displacement, "rot_rad": a.rotation,
                         "settle_move_m": a.settle_move, "held_ik": b.success, "move_ik_m": b.displacement,
                         "rot_ik_rad": b.rotation, "settle_move_ik_m": b.settle_move})

    solved, evaluated = np.isfinite(res.qhat), np.isfinite(res.qfc_exact)
    frames = pd.DataFrame({
        "status": [STATUS[s] for s in res.status], "solver": res.solver_status, "iterations": res.iterations,
        "qhat": res.qhat, "qfc_exact": res.qfc_exact, "n_labels": lab.sum(axis=1),
        "tip_dist_mean_m": np.where(lab.any(axis=1), np.abs(np.where(lab, res.tip_sdf, 0)).sum(1)
                                    / np.maximum(lab.sum(1), 1), np.nan)})
    RefinedHands(
        qpos=q_out, finger_actuated=act, finger_qpos=couple(act), robot_qpos=robot_q, tip_label=lab,
        tip_target=res.targets.target, tip_normal=res.targets.normal, tip_pos=res.tip_pos, tip_sdf=res.tip_sdf,
        qhat=np.where(solved, res.qhat, 0.0), qhat_valid=solved, qfc_exact=np.where(evaluated, res.qfc_exact, 0.0),
        qfc_evaluated=evaluated, status=res.status, object_pose=obj_pose, palm_label=res.targets.palm_label,
        palm_target=res.targets.palm_target, wrist_shift=wrist_shift(qpos, res),
        refined_joints=list(names.ARM_JOINTS), status_codes=list(STATUS), palm_sites=list(names.PALM_SITES),
        frames=frames, hold=pd.DataFrame(rows) if rows else None,
        clip=inputs.unit.clip, fps=float(ik.fps), object=obj_name, joint_names=list(names.BODY_JOINTS),
        finger_joint_names=list(names.HAND_JOINTS), finger_actuated_names=list(names.HAND_ACTUATED),
        fingertip_sites=list(names.FINGERTIP_SITES),
    ).write(out)
    m = refine_metrics(qpos, res, None if hold is None else np.array(hold),
                       None if hold_ik is None else np.array(hold_ik))
    metrics = {k: m[k] for k in METRIC_KEYS}
    log.info("%s: %s", unit, metrics)
    return metrics

"""Stage ``retarget`` (per clip): contact-aware whole-body IK from the human onto the G1.

Input: the ``load`` artifact of one clip (52 SMPL-H joints, body orientations,
object pose, human contact labels, subject height). The computation is
:func:`retarget.retarget` (GMR-style two-pass differential IK with mink and DAQP,
pelvis height from ground contact, soft foot sticking, object-relative palm
targets on opposite faces, soft non-penetration against floor and object,
optional object-height adaptation); see that module for the method.

Output artifact (`schemas.retarget.Retargeted`; world frame z up, metres, seconds, quaternions w x y z):

=======================  =====================================================
``qpos (T, 36)``         root position, root quaternion, the 29 body joints in
                         ``names.BODY_JOINTS`` order (attrs ``joint_names``)
``qvel (T, 35)``         root linear velocity (world, m/s), root angular
                         velocity (pelvis frame, rad/s; MuJoCo free joint),
                         joint speeds (rad/s); finite differences
``finger_qpos (T, 24)``  the neutral open hand pose (``names.HAND_JOINTS``;
                         fingers are not retargeted here, ``refine_hands``
                         does that)
``object_pose (T, 7)``   the object trajectory actually used (pos + wxyz of
                         the object frame): the reference for later stages
``link_pos/link_quat``   world poses of ``names.TRACKED_LINKS`` (T, 16, ...)
                         from the shared FK (``models.kinematics``) with the
                         fingers at the neutral pose
``site_pos/site_quat``   fingertip and palm sites (T, 12, ...)
``residual_pos (T, K)``  position residuals (m) of the IK terms named in
                         attrs ``pos_terms``; ``residual_pos_active`` marks
                         the frames where each term was on
``residual_rot (T, R)``  orientation residuals (rad), attrs ``rot_terms``
``stance (T, 2)``        human foot stance used for foot sticking (left, right)
``human_contact (T, 2)`` human hand contact (left, right)
=======================  =====================================================

Attrs: joint names, fps, scaling mode, scale factors, object height scale.
Table ``frames``: per-frame diagnostics (QP steps, collision rows, slack,
penetration, hand-object distances, assigned palm faces, errors).

Metrics: ``fps`` (frames solved per second, one core), ``keypoint_err_mean_m``,
``foot_slide_frac``, ``penetration_frac``, ``penetration_max_m``,
``joint_limit_violations``, ``joint_vel_max_rad_s``, ``contact_preservation``,
``infeasible_frames``, ``object_height_scale`` (definitions in
``retarget.metrics``).
"""

from __future__ import annotations

import logging
from typing import Literal

import numpy as np
from pydantic import Field

from models import objects
from models.robot import names
from pipeline.stage import Inputs, Metrics, StageError, StageParams
from pipeline.store import ArtifactWriter
from retarget import METRIC_KEYS, DegenerateMotion, HumanMotion, RetargetConfig, SolverConfig, retarget
from retarget.table import TableError
from schemas import SchemaError
from schemas.clip import Clip
from schemas.retarget import Retargeted

__all__ = ["Params", "run", "HEADLINE", "SCHEMA"]

log = logging.getLogger(__name__)

DATA_FILES = ("ik/smplh_to_g1.yaml",)
HEADLINE = ("contact_preservation", "foot_slide_frac", "penetration_frac", "fps")
SCHEMA = Retargeted.SCHEMA


class Params(StageParams):
    scaling: Literal["ground_contact", "height_table"] = Field(
        "ground_contact", description="pelvis height from the feet on the floor, or GMR per-segment height scaling")
    object_reach: Literal["adapt", "preserve"] = Field(
        "adapt", description="adapt: lower the object by the least factor that restores out-of-reach contacts")
    reach_threshold: float = Field(0.9, gt=0.0, le=1.0, description=(
        "contact preservation and held stance feet on the floor the adapt search must reach"))
    ground_tol_m: float = Field(0.005, gt=0.0, description="a held stance sole this close to the floor is on it")
    reach_min_factor: float = Field(0.5, gt=0.0, le=1.0, description="smallest object height factor adapt may use")
    collisions: bool = Field(True, description="soft non-penetration against floor, object and the robot itself")
    pass1_iters: int = Field(1, ge=0, description="QP steps of the orientation-first pass per frame")
    pass2_iters: int = Field(3, ge=1, description="maximum QP steps of the position pass per frame")
    palm_standoff_m: float = Field(0.012, ge=0.0, le=0.05, description="palm target distance outside the surface")


def _config(p: Params) -> RetargetConfig:
    return RetargetConfig(
        scaling=p.scaling, object_reach=p.object_reach, reach_threshold=p.reach_threshold, ground_tol_m=p.ground_tol_m,
        reach_min_factor=p.reach_min_factor, palm_standoff_m=p.palm_standoff_m,
        solver=SolverConfig(pass1_iters=p.pass1_iters, pass2_iters=p.pass2_iters, collisions=p.collisions),
    )


def _motion(art, unit: str) -> tuple[HumanMotion, str]:
    try:
        clip = Clip.read(art, only=("joints", "body_quat", "contact", "object_pose"))
    except SchemaError as e:
        raise StageError(f"{unit}: load artifact: {e}") from e
    motion = HumanMotion(
        joints=np.asarray(clip.joints, dtype=np.float64),
        body_quat=np.asarray(clip.body_quat, dtype=np.float64),
        contact=np.asarray(clip.contact, dtype=np.int8),
        object_pose=np.asarray(clip.object_pose, dtype=np.float64),
        joint_names=tuple(clip.joint_names),
        joint_parents=tuple(int(p) for p in clip.joint_parents),
        fps=float(clip.fps),
        height_m=float(clip.height_m),
    )
    obj = str(clip.object)
    if obj not in objects.names():
        raise StageError(f"{unit}: object {obj!r} is not in the object library ({', '.join(objects.names())})")
    return motion, obj


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    unit = inputs.unit.name
    motion, obj = _motion(inputs.one("load"), unit)
    try:
        res = retarget(motion, obj, _config(params))
    except DegenerateMotion as e:
        raise StageError(f"{unit}: degenerate human motion: {e}") from e
    except TableError as e:
        raise StageError(f"{unit}: retargeting table: {e}") from e

    if not res.reach.restored:
        log.warning("%s: reach score %.3f < %.2f even with the object's lift scaled by %.2f (contact "
                    "preservation %.3f, held stance soles on the floor %.3f); using that factor", unit,
                    res.reach.score, params.reach_threshold, res.reach.factor, res.metrics["contact_preservation"],
                    res.summary["stance_grounded_frac"])
    poses = res.fk
    Retargeted(
        qpos=res.qpos, qvel=res.qvel, finger_qpos=res.finger_qpos, object_pose=res.object_pose,
        link_pos=poses.link_pos, link_quat=poses.link_quat, site_pos=poses.site_pos, site_quat=poses.site_quat,
        residual_pos=res.residual_pos, residual_pos_active=res.residual_pos_active, residual_rot=res.residual_rot,
        stance=res.stance, human_contact=res.human_contact, link_names=list(poses.link_names),
        site_names=list(poses.site_names), frames=res.frames,
        clip=inputs.unit.clip, fps=motion.fps, joint_names=list(names.BODY_JOINTS),
        finger_joint_names=list(names.HAND_JOINTS), tracked_links=list(names.TRACKED_LINKS),
        scaling=params.scaling, scale_factors=res.scales, object=obj, object_reach=params.object_reach,
        object_height_scale=res.reach.factor, human_height_m=motion.height_m, pos_terms=list(res.pos_terms),
        rot_terms=list(res.rot_terms), summary=res.summary,
    ).write(out)
    metrics = {k: res.metrics[k] for k in METRIC_KEYS}
    log.info("%s: %s", unit, metrics)
    return metrics

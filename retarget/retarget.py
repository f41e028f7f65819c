"""Retarget one human-object clip onto the G1: targets, sequential IK, reach adaptation, metrics.

:func:`retarget` is the whole per-clip computation behind ``stages/retarget.py``
and ``benchmarks/retarget_quality.py``:

1. check the human motion (``retarget.validate``);
2. build the per-frame targets once: matched-frame orientations and scaled
   relative positions (``retarget.targets``), foot stance with hysteresis
   (``retarget.stance``), object-frame palm targets with opposite-face assignment
   (``retarget.contacts``);
3. solve the frames in order with one :class:`~retarget.solver.WholeBodyIK`
   (built once per clip, warm-started frame to frame); stance feet are stuck to
   where they touched down (soft);
4. with ``object_reach="adapt"``, if too few contact frames are kept, or the
   held stance feet leave the floor while a hand is on the object (the robot
   stretching up to an object carried at a person's height), repeat 3 with the
   object's height above rest scaled by the least-change factor that restores
   both (``retarget.reach``);
5. evaluate the trajectory with forward kinematics: distances of every
   collision geom to floor and object, foot slide, residuals, metrics
   (``retarget.metrics``).

World frame z up, metres, seconds, quaternions (w, x, y, z). Output qpos is
``(T, 7 + 29)``: root position, root quaternion, ``names.BODY_JOINTS``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from models.kinematics import FKResult, RobotKinematics
from models.robot import names
from retarget import metrics as M
from retarget.config import RetargetConfig
from retarget.evaluation import Evaluation, clip_metrics, evaluate, residuals
from retarget.model import neutral_finger_qpos
from retarget.reach import ReachSearch, search_height_factor
from retarget.sequence import ClipSolve, Run, single_thread
from retarget.targets import HumanMotion
from retarget.validate import check_motion
from spatial.transforms import quat_conj, quat_mul, quat_to_axis_angle

__all__ = ["RetargetConfig", "RetargetResult", "retarget", "METRIC_KEYS"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]

#: The manifest metrics, in the order the report shows them.
METRIC_KEYS = (
    "fps",
    "keypoint_err_mean_m",
    "foot_slide_frac",
    "penetration_frac",
    "penetration_max_m",
    "joint_limit_violations",
    "joint_vel_max_rad_s",
    "contact_preservation",
    "infeasible_frames",
    "object_height_scale",
)


@dataclass
class RetargetResult:
    """Everything the stage writes. Shapes: T frames, L tracked links, K position terms, R rotation terms."""

    qpos: F64  # (T, 36) root pos, root wxyz, BODY_JOINTS
    qvel: F64  # (T, 35) root lin (world), root ang (local), joints
    finger_qpos: F64  # (T, 24) names.HAND_JOINTS, neutral open pose
    object_pose: F64  # (T, 7) the object trajectory used
    fk: FKResult  # world poses of names.TRACKED_LINKS and the fingertip/palm sites (shared FK)
    residual_pos: F64  # (T, K) m
    residual_pos_active: NDArray[np.bool_]
    pos_terms: tuple[str, ...]
    residual_rot: F64  # (T, R) rad
    rot_terms: tuple[str, ...]
    stance: NDArray[np.bool_]  # (T, 2)
    human_contact: NDArray[np.bool_]  # (T, 2)
    palm_face: NDArray[np.int64]  # (T, 2)
    frames: dict[str, NDArray]  # per-frame diagnostics (parquet columns)
    metrics: dict[str, float | int]
    scales: dict[str, float]
    reach: ReachSearch
    summary: dict[str, float | int | str | bool]


def _qvel(qpos: F64, fps: float) -> F64:
    """Finite-difference velocities (T, 35) of (T, 36) robot qpos: root linear (world, m/s), root
    angular (local frame, rad/s, MuJoCo free-joint convention), joints (rad/s). Central differences
    inside, one-sided at the ends."""
    T = qpos.shape[0]
    out = np.zeros((T, 35))
    if T < 2:
        return out
    i0 = np.clip(np.arange(T) - 1, 0, T - 1)
    i1 = np.clip(np.arange(T) + 1, 0, T - 1)
    dt = (i1 - i0)[:, None] / fps
    out[:, :3] = (qpos[i1, :3] - qpos[i0, :3]) / dt
    dq = quat_mul(quat_conj(qpos[i0, 3:7]), qpos[i1, 3:7])
    out[:, 3:6] = quat_to_axis_angle(dq) / dt
    out[:, 6:] = (qpos[i1, 7:] - qpos[i0, 7:]) / dt
    return out


def retarget(motion: HumanMotion, object_name: str, cfg: RetargetConfig | None = None) -> RetargetResult:
    """Retarget one clip (module docstring). Raises ``retarget.validate.DegenerateMotion`` on bad input."""
    cfg = cfg or RetargetConfig()
    check_motion(motion.joints, motion.joint_parents, motion.joint_names)
    with single_thread(cfg.single_thread):
        clip = ClipSolve(motion, object_name, cfg)
        runs: dict[float, tuple[Run, Evaluation]] = {}

        held = clip.stance & (clip.foot_hold >= 1.0) & clip.human_contact.any(axis=1)[:, None]

        def attempt(f: float) -> float:
            run = clip.solve(f)
            ev = evaluate(clip, run)
            runs[f] = (run, ev)
            return min(M.contact_preservation(clip.human_contact, ev.hand_dist),
                       M.stance_grounded_frac(ev.sole[:, :, 2], held, cfg.ground_tol_m))

        if cfg.object_reach == "preserve":
            s = attempt(1.0)
            reach = ReachSearch(1.0, s, [(1.0, s)])
        else:
            reach = search_height_factor(attempt, cfg.reach_threshold, min_factor=cfg.reach_min_factor,
                                         steps=cfg.reach_steps)
        run, ev = runs[reach.factor]
    res_pos, res_act, pnames, res_rot, rnames = residuals(clip, run, ev)
    metrics = clip_metrics(clip, run, ev, res_pos, res_act)
    qpos = clip.ikm.robot_qpos(run.qpos)
    T = motion.frames
    frames = {
        "frame": np.arange(T),
        "t_s": np.arange(T) / motion.fps,
        "qp_steps": run.iters,
        "qp_failed": ~run.ok,
        "collision_rows": run.rows,
        "slack_max_m": run.slack,
        "penetration_m": ev.depth,
        "penetration_object_m": ev.depth_object,
        "penetration_floor_m": ev.depth_floor,
        "self_penetration_m": ev.depth_self,
        "left_stance": clip.stance[:, 0],
        "right_stance": clip.stance[:, 1],
        "left_human_contact": clip.human_contact[:, 0],
        "right_human_contact": clip.human_contact[:, 1],
        "left_hand_object_m": ev.hand_dist[:, 0],
        "right_hand_object_m": ev.hand_dist[:, 1],
        "left_palm_face": clip.plan.face[:, 0],
        "right_palm_face": clip.plan.face[:, 1],
        "pelvis_height_m": qpos[:, 2],
        "keypoint_err_m": np.array([M.keypoint_err_mean(np.where(a, r, np.nan)) for r, a in zip(res_pos, res_act)]),
        "rot_err_mean_rad": res_rot.mean(axis=1),
    }
    summary = {
        "scaling": cfg.scaling,
        "robot_height_m": clip.table.robot_height_m,
        "object_reach": cfg.object_reach,
        "reach_restored": bool(reach.restored),
        "reach_tried": [list(x) for x in reach.tried],
        "stance_grounded_frac": M.stance_grounded_frac(ev.sole[:, :, 2], held, cfg.ground_tol_m),
        "solve_runs": len(reach.tried),
        "solve_cpu_s": float(run.seconds),
        "solve_wall_s": float(run.wall_seconds),
        "qp_steps_mean": float(run.iters.mean()),
        "rot_err_mean_rad": float(res_rot.mean()),
        "pelvis_xy_err_mean_m": float(res_pos[:, pnames.index(f"{clip.table.root.robot}_xy")].mean()),
        "slack_frames": int((run.slack > 1e-3).sum()),
        "penetration_object_max_m": float(ev.depth_object.max()),
        "penetration_floor_max_m": float(ev.depth_floor.max()),
        "self_penetration_frac": float((ev.depth_self > 0.02).mean()),
        "self_penetration_max_m": float(ev.depth_self.max()),
    }
    log.info("retarget %d frames: %s", T, {k: round(v, 4) if isinstance(v, float) else v for k, v in metrics.items()})
    return RetargetResult(
        qpos=qpos, qvel=_qvel(qpos, motion.fps), finger_qpos=np.tile(neutral_finger_qpos(), (T, 1)),
        object_pose=run.object_pose, fk=RobotKinematics(clip.ikm.model)(run.qpos[:, : names.NQ_ROBOT]),
        residual_pos=res_pos,
        residual_pos_active=res_act, pos_terms=pnames, residual_rot=res_rot, rot_terms=rnames,
        stance=clip.stance, human_contact=clip.human_contact, palm_face=clip.plan.face, frames=frames,
        metrics=metrics, scales=clip.targets.scales, reach=reach, summary=summary,
    )

"""Refine a retargeted clip's arms and fingers frame by frame (pelvis, legs and waist untouched).

Inputs are arrays in the retarget artifact's layout (world frame, metres, wxyz):
``qpos (T, 36)`` root + ``names.BODY_JOINTS``, ``finger_qpos (T, 24)``
(``names.HAND_JOINTS``), ``object_pose (T, 7)`` and the human joints and
contact labels of the load artifact. One :class:`~grasp.problem.GraspProblem`
is built per call and reused (warm-started) over all frames.

Frame status (``STATUS``): ``pass`` = no labelled fingertip, arms kept at IK and
fingers relaxed, no solve (unless the relaxed fingertips would be inside the
object: then one solve with all labels off moves them out); ``ok`` = solved; ``failed`` = the solver failed, the
IK solution is kept and the frame is counted.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from numpy.typing import NDArray

from grasp.problem import GraspProblem, ProblemConfig, relaxed_fingers
from grasp.targets import FingerTargets, TargetConfig, fingertip_targets, surface_query
from grasp.wrench import exact_qfc, force_generators, generator_wrenches
from models.geometry import object_sdf
from models.kinematics import RobotKinematics, robot_model, robot_qpos
from models.robot import names
from spatial.transforms import quat_to_mat

__all__ = ["STATUS", "RefineConfig", "RefineResult", "refine_clip", "arm_hand_x", "full_robot_qpos"]

log = logging.getLogger(__name__)
F64 = NDArray[np.float64]
STATUS = ("pass", "ok", "failed")
_ARM_IDX = [names.BODY_JOINTS.index(j) for j in names.ARM_JOINTS]
_ACT_IN_HAND = [names.HAND_JOINTS.index(j) for j in names.HAND_ACTUATED]


@dataclass(frozen=True)
class RefineConfig:
    """``exact_stride``: exact Q_FC on every n-th contact frame; ``tip_contact_tol`` (m): a labelled
    tip counts as a contact for the exact Q_FC when within this distance of the surface;
    ``inject_failure``: frames whose solve is forced to fail (fault injection for tests);
    ``pass_pen_tol`` (m): a no-contact frame whose relaxed fingertips are deeper than this
    inside the object is solved with all labels off (penetration only) and stays a pass frame;
    ``replane``: re-solves of a contact frame, each with every fingertip's penetration plane moved to
    the object-surface point nearest the previous solve's fingertip (``grasp.problem``: the
    tangent planes at the targets are exact only on flat faces), kept only when it lowers the
    fingertip terms measured on the true surface (attraction + signed-distance penetration: on a thin
    wall the nearest point can lie on the far face); 0: the target planes only."""

    problem: ProblemConfig = field(default_factory=ProblemConfig)
    targets: TargetConfig = field(default_factory=TargetConfig)
    exact_stride: int = 1
    tip_contact_tol: float = 0.005
    inject_failure: tuple[int, ...] = ()
    pass_pen_tol: float = 0.001
    replane: int = 1


@dataclass
class RefineResult:
    """Per frame: ``x (T, 26)`` refined, ``x_ik``, ``status (T,)`` index into ``STATUS``,
    ``qhat (T,)`` (NaN where not solved), ``qfc_exact (T,)`` (NaN off the subsample),
    ``tip_pos (T, 10, 3)``, ``tip_sdf (T, 10)`` m, ``targets``, ``iterations``, ``solve_s``."""

    x: F64
    x_ik: F64
    status: NDArray[np.int8]
    solver_status: list[str]
    qhat: F64
    qfc_exact: F64
    tip_pos: F64
    tip_sdf: F64
    targets: FingerTargets
    iterations: NDArray[np.int32]
    solve_s: float
    n_solved: int


def arm_hand_x(qpos36: F64, finger_qpos: F64) -> F64:
    """Decision-variable layout ``(T, 26)`` from body qpos (T, 36) and 24 finger joints."""
    return np.concatenate([qpos36[:, 7:][:, _ARM_IDX], finger_qpos[:, _ACT_IN_HAND]], axis=1)


def full_robot_qpos(qpos36: F64, x: F64) -> F64:
    """Robot qpos ``(T, NQ_ROBOT)``: root and non-arm joints from ``qpos36``, arms and fingers from ``x``."""
    body = qpos36[:, 7:].copy()
    body[:, _ARM_IDX] = x[:, : len(_ARM_IDX)]
    return robot_qpos(qpos36[:, :3], qpos36[:, 3:7], body, x[:, len(_ARM_IDX):])


def _exact_qfc(tg: FingerTargets, tips: F64, sdf_t: F64, nrm_t: F64, object_pose: F64, cfg: RefineConfig,
               pcfg: ProblemConfig) -> F64:
    """Exact force-closure quality ``(T,)`` of the refined fingertips on every ``exact_stride``-th contact
    frame: NaN on frames not evaluated, -1 where no labelled tip is within ``tip_contact_tol`` (m) of the surface."""
    qfc = np.full(tips.shape[0], np.nan)
    contact_frames = np.flatnonzero(tg.label.any(axis=1))
    for t in contact_frames[:: max(1, cfg.exact_stride)]:
        on = tg.label[t] & (np.abs(sdf_t[t]) <= cfg.tip_contact_tol)
        if not on.any():
            qfc[t] = -1.0
            continue
        w = generator_wrenches(tips[t, on], nrm_t[t, on], object_pose[t, :3], pcfg.object_size, pcfg.friction)
        qfc[t] = exact_qfc(w.reshape(-1, 6))
    return qfc


def _true_tip_cost(tips: F64, sdf: F64, target: F64, label: F64, pcfg: ProblemConfig) -> float:
    """The fingertip terms of the objective on the object's true surface: attraction of the labelled tips to
    their targets plus penetration by the signed distance (not by a plane), weights ``la`` and ``lp``."""
    return float(pcfg.la * (label * np.linalg.norm(tips - target, axis=1)).sum()
                 + pcfg.lp * np.maximum(-sdf, 0.0).sum())


def _tips_on_surface(prob: GraspProblem, p: F64, sdf, pose: F64, target: F64, label: F64, x: F64
                     ) -> tuple[float, F64, F64]:
    """The fingertips of solution ``x`` on the object's true surface (``pose`` (1, 7)): their
    `_true_tip_cost`, and the nearest surface points and outward normals (K, 3), world."""
    tips = np.asarray(prob.tips_fn(x, p)[0]).T  # (K, 3) world
    d, near, out = surface_query(sdf, pose, tips[None])
    return _true_tip_cost(tips, d[0], target, label, prob.cfg), near[0], out[0]


def refine_clip(qpos36: F64, finger_qpos: F64, object_pose: F64, joints: F64, contact: NDArray,
                joint_names: tuple[str, ...], obj, cfg: RefineConfig | None = None,
                problem: GraspProblem | None = None) -> RefineResult:
    """Refine every frame (see the module docstring); never raises on a solver failure."""
    cfg = cfg or RefineConfig()
    qpos36 = np.asarray(qpos36, dtype=np.float64)
    object_pose = np.asarray(object_pose, dtype=np.float64)
    t_n = qpos36.shape[0]
    model = robot_model()
    prob = problem or GraspProblem(model, cfg.problem)
    fm = prob.cfg.friction
    tg = fingertip_targets(np.asarray(joints, dtype=np.float64), contact, joint_names, object_pose, obj, cfg.targets)
    x_ik = arm_hand_x(qpos36, np.asarray(finger_qpos, dtype=np.float64))
    torso = RobotKinematics(model, links=("torso_link",), sites=())(full_robot_qpos(qpos36, x_ik))
    torso_p, torso_r = torso.link_pos[:, 0], quat_to_mat(torso.link_quat[:, 0])
    forces, torsion = force_generators(tg.normal.reshape(-1, 3), fm)
    g = fm.per_contact
    forces, torsion = forces.reshape(t_n, -1, g, 3), torsion.reshape(t_n, -1, g, 3)
    # a palm target acts on frames where that hand's fingertips are labelled too
    hand_on = np.stack([tg.label[:, :5].any(axis=1), tg.label[:, 5:].any(axis=1)], axis=1)
    palm_c = (tg.palm_label & hand_on).astype(np.float64)
    x_out = x_ik.copy()
    status = np.zeros(t_n, np.int8)
    solver_status = ["pass"] * t_n
    qhat = np.full(t_n, np.nan)
    iters = np.zeros(t_n, np.int32)
    relax = relaxed_fingers()
    kin_tips = RobotKinematics(model, links=(), sites=names.FINGERTIP_SITES)
    sdf = object_sdf(obj)
    relaxed_x = x_ik.copy()
    relaxed_x[:, len(_ARM_IDX):] = relax
    relaxed_sdf, _, _ = surface_query(sdf, object_pose, kin_tips(full_robot_qpos(qpos36, relaxed_x)).site_pos)
    x_prev, solved_prev = x_ik[0], False
    t0 = time.thread_time()  # CPU time of this thread: IPOPT runs here, one core
    n_solved = 0
    for t in range(t_n):
        c = tg.label[t].astype(np.float64)
        if not c.any():
            x_out[t, len(_ARM_IDX):] = relax
            if relaxed_sdf[t].min() >= -cfg.pass_pen_tol:
                x_prev, solved_prev = x_out[t], False
                continue
            # the relaxed hand is inside the object: solve with no contact labels, so only the
            # penetration, relaxation and arm terms act (the frame stays a pass-through frame)
            p = prob.params(torso_p[t], torso_r[t], x_ik[t], x_prev, float(t > 0), tg.target[t], tg.normal[t], c,
                            forces[t], torsion[t], object_pose[t, :3])
            res = prob.solve(p, x_out[t])
            n_solved += 1
            iters[t] = res.iterations
            solver_status[t] = f"pass/{res.status}"
            if res.ok:
                x_out[t] = res.x
            x_prev, solved_prev = x_out[t], False
            continue
        args = (torso_p[t], torso_r[t], x_ik[t], x_prev, float(t > 0), tg.target[t], tg.normal[t], c,
                forces[t], torsion[t], object_pose[t, :3], tg.palm_target[t], tg.palm_normal[t], palm_c[t])
        p = prob.params(*args)
        if t in cfg.inject_failure:
            p = p.copy()
            p[-3:] = np.nan  # a corrupt parameter: IPOPT reports an invalid number and fails
        x0 = x_prev if solved_prev else x_ik[t]
        res = prob.solve(p, x0)
        n_solved += 1
        iters[t] = res.iterations
        on_surface = partial(_tips_on_surface, prob, p, sdf, object_pose[t:t + 1], tg.target[t], c)
        if cfg.replane and res.ok:
            cost, near, out = on_surface(res.x)
        for _ in range(cfg.replane if res.ok else 0):
            again = prob.solve(prob.params(*args, pen_pt=near, pen_nrm=out), res.x)  # fps: frames, not solves
            iters[t] += again.iterations
            if not again.ok:
                break
            cost_a, near_a, out_a = on_surface(again.x)
            if cost_a >= cost:
                break  # the planes moved, the true surface says no better: keep the previous solve
            res, cost, near, out = again, cost_a, near_a, out_a
        solver_status[t] = res.status
        if res.ok:
            x_out[t], status[t], qhat[t] = res.x, 1, res.qhat
        else:
            x_out[t], status[t] = x_ik[t], 2
            log.warning("frame %d: solver failed (%s); keeping the IK solution", t, res.status)
        x_prev, solved_prev = x_out[t], res.ok
    solve_s = time.thread_time() - t0

    tips = kin_tips(full_robot_qpos(qpos36, x_out)).site_pos
    sdf_t, _, nrm_t = surface_query(sdf, object_pose, tips)
    qfc = _exact_qfc(tg, tips, sdf_t, nrm_t, object_pose, cfg, prob.cfg)
    return RefineResult(x=x_out, x_ik=x_ik, status=status, solver_status=solver_status, qhat=qhat, qfc_exact=qfc,
                        tip_pos=tips, tip_sdf=sdf_t, targets=tg, iterations=iters, solve_s=solve_s,
                        n_solved=n_solved)

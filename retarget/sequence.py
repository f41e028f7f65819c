"""The sequential IK solve of one clip (steps 2 and 3 of :mod:`retarget.retarget`): the per-frame targets
built once, then every frame solved in order by one warm-started :class:`~retarget.solver.WholeBodyIK`,
stance feet stuck where they touched down. World frame z up, metres, seconds, quaternions (w, x, y, z).
"""

from __future__ import annotations

import contextlib
import logging
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from models import objects
from models.robot import names
from retarget.config import RetargetConfig
from retarget.contacts import PalmPlan, lead_in_blend, lead_in_runs, plan_palm_targets, to_object_frame, to_world
from retarget.model import IKModel, ik_model
from retarget.reach import scale_object_height
from retarget.solver import FrameTargets, WholeBodyIK
from retarget.stance import detect_stance, hold_weights
from retarget.table import TableError, validate
from retarget.targets import HumanMotion, HumanTargets, human_targets, joint_mean, tpose_orientations
from spatial.transforms import quat_from_yaw, quat_yaw

__all__ = ["ClipSolve", "Run", "single_thread"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]


@dataclass
class Run:
    """One sequential solve of a clip."""

    factor: float
    object_pose: F64  # (T, 7)
    qpos: F64  # (T, nq) full model qpos
    ok: NDArray[np.bool_]
    iters: NDArray[np.int64]
    slack: F64
    rows: NDArray[np.int64]
    foot_lock: F64  # (T, 2, 3) stance sole targets (NaN off stance)
    palm_world: F64  # (T, 2, 3)
    seconds: float  # CPU time of the solving thread (s): one core, insensitive to other load
    wall_seconds: float


def single_thread(enabled: bool):
    """Limit BLAS to one thread (when ``enabled`` and threadpoolctl is installed): ``fps`` is then per core."""
    if not enabled:
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        log.warning("threadpoolctl not installed: BLAS may use several threads (fps is then not per core)")
        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


class ClipSolve:
    """Everything about one clip that does not depend on the object height factor."""

    def __init__(self, motion: HumanMotion, object_name: str, cfg: RetargetConfig):
        self.motion = motion
        self.cfg = cfg
        self.obj = objects.get(object_name)
        self.ikm: IKModel = ik_model(object_name, cfg.table)
        t = self.ikm.table
        self.table = t
        errs = validate(t, self.ikm.model, motion.joint_names, names.BODY_JOINTS)
        if errs:
            raise TableError(f"{t.path} does not fit this motion/robot: " + "; ".join(errs))
        self.targets: HumanTargets = human_targets(motion, t, tpose_orientations(self.ikm), cfg.scaling)
        toes = [motion.joints[:, motion.index(f.human_toe)] for f in t.feet]
        self.stance = np.stack([detect_stance(x, cfg.stance) for x in toes], axis=1)
        self.foot_hold = hold_weights(self.stance, cfg.stance.release_frames, cfg.stance.onset_frames)
        names_ = motion.joint_names
        hc = []
        for h in t.hands:
            a, b = names_.index(h.contact[0]), names_.index(h.contact[1])
            hc.append((motion.contact[:, a: b + 1] == 1).any(axis=1))
        self.human_contact = np.stack(hc, axis=1)
        palm = np.stack([joint_mean(motion, h.human_palm) for h in t.hands], axis=1)  # (T, 2, 3)
        self.plan: PalmPlan = plan_palm_targets(to_object_frame(palm, motion.object_pose), self.human_contact,
                                                self.obj, standoff=cfg.palm_standoff_m, inset=cfg.face_inset_m,
                                                approach=cfg.approach_frames, approach_m=cfg.approach_m)
        solver_cfg = replace(cfg.solver, root_height="target" if cfg.scaling == "height_table" else "free")
        self.ik = WholeBodyIK(self.ikm, motion.fps, solver_cfg)
        m = self.ikm.model
        self.sole_site = [int(m.site(f.sole).id) for f in t.feet]
        self.foot_body = [int(m.body(f.link).id) for f in t.feet]
        self.palm_site = [int(m.site(h.palm_site).id) for h in t.hands]

    # ------------------------------------------------------------------ solve
    def _initial_qpos(self) -> F64:
        q = self.ikm.qpos0.copy()
        q[:2] = self.targets.root_xy[0]
        q[3:7] = quat_from_yaw(quat_yaw(self.motion.body_quat[0, self.motion.index(self.table.root.human)]))
        return q

    def _palm(self, s: int) -> tuple[F64, F64]:
        """Hand ``s``'s palm site position and palm normal (world) in the IK's current state."""
        d, h = self.ik.configuration.data, self.table.hands[s]
        return d.site_xpos[self.palm_site[s]].copy(), d.site_xmat[self.palm_site[s]].reshape(3, 3) @ np.asarray(
            h.palm_normal)

    def _lock(self, s: int) -> tuple[F64, F64]:
        d = self.ik.configuration.data
        p = d.site_xpos[self.sole_site[s]].copy()
        p[2] = 0.0
        return p, quat_from_yaw(quat_yaw(d.xquat[self.foot_body[s]]))

    def solve(self, factor: float) -> Run:
        T = self.motion.frames
        pose = scale_object_height(self.motion.object_pose, factor, self.obj)
        plan = self.plan
        palm_world = to_world(np.nan_to_num(plan.pos), pose)
        zero = pose.copy()
        zero[:, :3] = 0.0
        palm_dir = -to_world(np.nan_to_num(plan.normal), zero)
        palm_dir[~plan.target] = (0.0, 0.0, -1.0)  # placeholder where the palm term is off
        tg = self.targets
        ik = self.ik
        nq = self.ikm.model.nq
        out = np.zeros((T, nq))
        ok = np.ones(T, dtype=bool)
        iters = np.zeros(T, dtype=np.int64)
        rows = np.zeros(T, dtype=np.int64)
        slack = np.zeros(T)
        foot_lock = np.full((T, 2, 3), np.nan)
        lock_p = np.zeros((2, 3))
        lock_q = np.tile([1.0, 0, 0, 0], (2, 1))
        leads = {(s, a): b for s, a, b in lead_in_runs(plan) if a > 0}
        blending: dict[int, tuple[int, int, F64, F64]] = {}  # hand -> lead-in start, onset, palm, normal
        cap = self.table.pelvis_cap
        z_max = np.full(T, np.inf)
        ik.reset(self._initial_qpos())
        t0, c0 = time.perf_counter(), time.thread_time()
        for t in range(T):
            ik.set_object_pose(pose[t])
            st = self.stance[t]
            for s in range(2):
                if (s, t) in leads:  # the palm where the previous frame left it, in the object frame
                    p0, d0 = self._palm(s)
                    blending[s] = (t, leads[(s, t)], to_object_frame(p0[None, None], pose[t - 1:t])[0, 0], d0)
                if s in blending:
                    a, b, p0, d0 = blending[s]
                    if t >= b:
                        del blending[s]
                    else:
                        p, palm_dir[t, s] = lead_in_blend(t, a, b, p0, d0, plan.pos[t, s], palm_dir[t, s])
                        palm_world[t, s] = to_world(p[None, None], pose[t:t + 1])[0, 0]
            ft = FrameTargets(rot=tg.rot[t], rel=tg.rel[t], root_xy=tg.root_xy[t], root_z=float(tg.root_z[t]),
                              stance=st, foot_pos=lock_p, foot_quat=lock_q, contact=plan.target[t],
                              palm_pos=palm_world[t], palm_dir=palm_dir[t], root_z_max=float(z_max[t]),
                              foot_hold=self.foot_hold[t])
            if t == 0:  # settle: stance feet on the floor, free to slide, then stuck where they landed
                ik.solve(replace(ft, foot_xy_free=True), settle=True)
            for s in range(2):
                if st[s] and (t == 0 or not self.stance[t - 1, s]):
                    lock_p[s], lock_q[s] = self._lock(s)
            r = ik.solve(ft, settle=(t == 0))
            out[t] = r.qpos
            if t == 0 and cap is not None:  # the seam frame stands uncapped; the bound comes down from it
                z_max = cap.limits(float(r.qpos[2]), np.arange(T) / self.motion.fps)
            ok[t], iters[t], rows[t], slack[t] = r.ok, r.iters, r.rows_max, r.slack_max
            foot_lock[t, st] = lock_p[st]
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        return Run(factor, pose, out, ok, iters, slack, rows, foot_lock, palm_world, cpu, wall)

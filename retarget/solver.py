"""Whole-body differential IK for the G1, built once and reused frame to frame.

:class:`WholeBodyIK` owns one mink ``Configuration`` and every term and limit
of the retargeting problem, created once from the table (``retarget.table``):
the frame terms in one :class:`~retarget.tasks.TaskStack`, the joint ranges of
``mink.ConfigurationLimit``, the speed limits and the soft collision rows.
Each frame only targets and costs (plain arrays) change. A frame is solved
warm-started from the previous frame's solution in two passes (GMR style):

1. orientation first: every matched frame's orientation, position only on the
   pelvis (world x, y) and the stance feet; on warm-started frames one step
   inside a quarter of the trust region (it must not undo the contacts);
2. position refinement: adds the relative limb positions and the object-
   relative palm targets; up to ``pass2_iters`` steps.

Each pass runs QP steps (``retarget.qp``, DAQP). Every step respects the joint
limits, per-frame joint and root speed limits (bounds on the displacement from
the previous frame's solution), a per-step trust region and the soft
non-penetration rows against floor, object and the robot itself
(``retarget.collision``). Smoothness: damping on the step, an acceleration
term towards the constant-velocity prediction and a velocity term towards the
previous frame's solution, all on the QP diagonal (the acceleration term alone
rings: see the table's ``regularization``); a weak posture term towards the
home pose resolves redundancy.

Targets are world frame, metres, quaternions (w, x, y, z). The QP variables
are the robot's free joint (6) and its 29 body joints; fingers and the object
are fixed during a solve (the object's pose is set per frame).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import mink
import mujoco
import numpy as np
from numpy.typing import NDArray

from models import qp
from models.robot import names
from retarget.balance import SupportRows
from retarget.collision import SoftCollision
from retarget.model import IKModel
from retarget.tasks import FrameRef, TaskStack

__all__ = ["SolverConfig", "FrameTargets", "FrameResult", "WholeBodyIK"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class SolverConfig:
    """Iteration counts and switches of the per-frame solve.

    Attributes:
        pass1_iters: QP steps of the orientation-first pass.
        pass2_iters: maximum QP steps of the position pass.
        pass2_tol: the position pass stops once a step's largest component is below this (rad or m).
        settle_iters: maximum QP steps for the first frame (no speed limits, no acceleration term).
        settle_tol: first-frame convergence threshold.
        collisions: soft non-penetration rows on or off.
        balance: in double support, soft rows keeping the centre of mass over the feet
            (`retarget.balance`; needs the table's ``balance`` section).
        root_height: ``"free"`` (height from ground contact) or ``"target"`` (``FrameTargets.root_z``).
        lm_damping: global Levenberg-Marquardt damping on the QP diagonal.
        step_max: trust region of one QP step on joints and root rotation (rad).
        root_step_max: trust region of one QP step on the root position (m).
        pass1_step_scale: the orientation-first pass of a warm-started frame uses this fraction of
            the trust region: it nudges the posture towards the human limb orientations without
            undoing the previous frame's contacts (the settled first frame uses the full region).
        posture_scale: multiplies the table's posture weight (0: no pull towards the home pose,
            e.g. to recover an exactly reachable pose).
    """

    pass1_iters: int = 1
    pass2_iters: int = 3
    pass2_tol: float = 2e-3
    settle_iters: int = 150
    settle_tol: float = 1e-5
    collisions: bool = True
    balance: bool = True
    root_height: str = "free"
    lm_damping: float = 1e-6
    step_max: float = 0.2
    root_step_max: float = 0.05
    pass1_step_scale: float = 0.25
    posture_scale: float = 1.0


@dataclass
class FrameTargets:
    """Targets of one frame. ``F`` = number of matched frames in the table, in table order.

    Attributes:
        rot: (F, 4) world orientation targets of the matched robot frames.
        rel: (F, 3) world vectors anchor -> frame (rows without anchor or weight are ignored).
        root_xy: (2,) world x, y of the pelvis.
        root_z: pelvis height (used with ``root_height="target"``).
        stance: (2,) left/right foot in stance (foot sticking on).
        foot_pos: (2, 3) stance sole targets (world).
        foot_quat: (2, 4) stance foot orientation targets (world).
        foot_xy_free: stance feet only held on the floor (z), x and y free (first-frame settling).
        foot_hold: (2,) factor on a stance foot's height and orientation weights (1: fully held; less while
            it is let go before lift-off, `retarget.stance.hold_weights`).
        contact: (2,) left/right palm on the object.
        palm_pos: (2, 3) palm site targets (world).
        palm_dir: (2, 3) world direction the palm normal should point to (into the object).
        root_z_max: highest pelvis height (m) this frame may reach (a hard bound; ``inf``: none).
    """

    rot: F64
    rel: F64
    root_xy: F64
    root_z: float = 0.0
    stance: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(2, dtype=bool))
    foot_pos: F64 = field(default_factory=lambda: np.zeros((2, 3)))
    foot_quat: F64 = field(default_factory=lambda: np.tile([1.0, 0, 0, 0], (2, 1)))
    foot_xy_free: bool = False
    foot_hold: F64 = field(default_factory=lambda: np.ones(2))
    contact: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(2, dtype=bool))
    palm_pos: F64 = field(default_factory=lambda: np.zeros((2, 3)))
    palm_dir: F64 = field(default_factory=lambda: np.tile([0.0, 0, -1], (2, 1)))
    root_z_max: float = np.inf


@dataclass
class FrameResult:
    """Outcome of one frame's solve.

    ``qpos`` is the full model qpos; ``ok`` is False if any QP step failed (the
    step is then skipped); ``slack_max`` (m) is the largest collision slack
    used; ``rows_max`` the largest number of collision rows in a step.
    """

    qpos: F64
    ok: bool
    iters: int
    failed_steps: int
    slack_max: float
    rows_max: int


class _Configuration(mink.Configuration):
    """mink Configuration whose update skips ``mj_makeConstraint`` (the IK has no equality tasks)."""

    def update(self, q: np.ndarray | None = None) -> None:
        if q is not None:
            self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)


class WholeBodyIK:
    """The retargeting IK problem for one IK model (module docstring).

    Args:
        ikm: the IK model (``retarget.model.ik_model``).
        fps: frame rate of the motion (speed limits are per frame).
        config: iteration counts and switches.
    """

    def __init__(self, ikm: IKModel, fps: float, config: SolverConfig | None = None):
        self.ikm = ikm
        self.cfg = config or SolverConfig()
        self.dt = 1.0 / fps
        m = ikm.model
        t = ikm.table
        self.model = m
        self.configuration = _Configuration(m, ikm.qpos0.copy())
        self.act = ikm.active_dofs
        nv = m.nv

        # ---- frame terms (one stack, retarget.tasks), indices kept per role
        st = TaskStack(m)
        self.stack = st
        self.frames = t.frames
        ref = {f.robot: FrameRef.of(m, f.robot, f.type) for f in t.frames}
        self.rot_term = [st.add_rotation(ref[f.robot]) if max(f.rot) > 0 else -1 for f in t.frames]
        self.rel_term = [st.add_point(ref[f.robot], ref[f.anchor]) if f.anchor is not None and max(f.pos) > 0 else -1
                         for f in t.frames]
        root = t.root
        self.root_index = t.frames.index(root)
        self.root_term = st.add_point(ref[root.robot])
        self.foot_pos = [st.add_point(FrameRef.of(m, f.sole, "site")) for f in t.feet]
        self.foot_rot = [st.add_rotation(FrameRef.of(m, f.link, "body")) for f in t.feet]
        self.palm_pos = [st.add_point(FrameRef.of(m, h.palm_site, "site")) for h in t.hands]
        self.palm_dir = [st.add_axis(FrameRef.of(m, h.palm_site, "site"), h.palm_normal) for h in t.hands]
        fw, hw = t.foot_weights, t.hand_weights
        self._w_stance = (fw["stance_pos"], fw["stance_rot"])
        self._w_palm = (hw["contact_pos"], hw["contact_normal"])

        # ---- regularisation: identity-Jacobian terms added to the QP diagonal (retarget.qp)
        reg = t.regularization
        self.w_damping = np.zeros(nv)
        self.w_damping[self.act] = reg["damping"]
        self.w_accel = np.zeros(nv)
        self.w_accel[self.act] = reg["acceleration"]
        # the velocity term damps the floating base and the legs (the pelvis's ringing); the arms keep
        # following their contact targets undamped
        self.w_velocity = np.zeros(nv)
        lower = np.concatenate([self.act[:6], ikm.body_dofs[:len(names.LEG_JOINTS)]])
        self.w_velocity[lower] = reg.get("velocity", 0.0)  # tables without it: no velocity term
        self.w_posture = np.zeros(nv)
        self.w_posture[ikm.body_dofs] = reg["posture"] * self.cfg.posture_scale
        self.posture_target = ikm.qpos0[ikm.body_qpos].copy()
        self._zero_nv = np.zeros(nv)
        self._e_accel = np.zeros(nv)
        self._e_vel = np.zeros(nv)
        self._e_post = np.zeros(nv)
        self.q_pred: F64 | None = None
        self.q_hold: F64 | None = None

        # ---- limits: joint ranges from mink's ConfigurationLimit, applied as simple bounds
        self.climit = mink.ConfigurationLimit(m, gain=0.95)
        self._lim_qpos = ikm.body_qpos
        self._lim_lo = self.climit.lower[ikm.body_qpos]
        self._lim_hi = self.climit.upper[ikm.body_qpos]
        self.vmax = self._speed_limits()
        self._trust = np.full(self.act.size, self.cfg.step_max)
        self._trust[:3] = self.cfg.root_step_max
        self.collision = SoftCollision(ikm) if self.cfg.collisions else None
        # the settled first frame leaves its stance feet's floor pairs to the stance terms (per stance
        # state, left and right); every later frame keeps them (see _set_targets)
        self._settle_skip: dict[tuple[bool, bool], NDArray[np.bool_]] = {}
        if self.collision is not None:
            feet = [np.array([g for g in ikm.foot_geoms if m.geom_bodyid[g] == m.body(f.link).id]) for f in t.feet]
            for held in ((False, False), (True, False), (False, True), (True, True)):
                g = [feet[s] for s in range(2) if held[s]]
                self._settle_skip[held] = self.collision.floor_pairs(np.concatenate(g) if g else np.zeros(0, int))
        self._skip: NDArray[np.bool_] | None = None
        self._settling = False
        self._rho = (t.collision.slack_quadratic, t.collision.slack_linear)
        self.support = (SupportRows(m, m.body(root.robot).id, tuple(m.body(f.link).id for f in t.feet), t.balance)
                        if self.cfg.balance and t.balance is not None else None)
        self._balance_on = False
        self._root_z_max = np.inf

        self._dq = np.zeros(nv)
        self._q_prev: F64 | None = None
        self._q_prev2: F64 | None = None

    # ------------------------------------------------------------------ set-up
    def _speed_limits(self) -> F64:
        """Per-active-DoF speed limit (m/s, rad/s) from the table's ``velocity_limits``."""
        vl = self.ikm.table.velocity_limits
        v = np.empty(self.act.size)
        v[:3] = vl["root_linear"]
        v[3:6] = vl["root_angular"]
        for i, j in enumerate(names.BODY_JOINTS):
            v[6 + i] = next(val for key, val in vl.items() if key in j and not key.startswith("root_"))
        return v

    def reset(self, qpos: F64) -> None:
        """Start a new motion at ``qpos`` (full model qpos); clears the history."""
        self.configuration.update(np.asarray(qpos, dtype=np.float64).copy())
        self._q_prev = None
        self._q_prev2 = None
        self.q_pred = None

    @property
    def qpos(self) -> F64:
        return self.configuration.data.qpos.copy()

    def set_object_pose(self, pose: F64) -> None:
        """World pose (pos, wxyz) of the object for the next solve."""
        adr = self.ikm.object_qpos
        self.configuration.data.qpos[adr: adr + 7] = pose
        self.configuration.update()

    # ------------------------------------------------------------------ targets
    def _set_targets(self, tg: FrameTargets) -> None:
        st = self.stack
        for i in range(len(self.frames)):
            if self.rot_term[i] >= 0:
                st.target[self.rot_term[i]] = tg.rot[i]
            if self.rel_term[i] >= 0:
                st.target[self.rel_term[i], :3] = tg.rel[i]
        st.target[self.root_term, :3] = (tg.root_xy[0], tg.root_xy[1], tg.root_z)
        for s in range(2):
            st.target[self.foot_pos[s], :3] = tg.foot_pos[s]
            st.target[self.foot_rot[s]] = tg.foot_quat[s]
            st.target[self.palm_pos[s], :3] = tg.palm_pos[s]
            st.target[self.palm_dir[s], :3] = tg.palm_dir[s]
        # a held stance foot keeps its floor rows: a foot the ankle cannot keep flat (a deep squat, a
        # hold being let go or taken up) would otherwise tilt its heel or toe into the floor. The settled
        # first frame (the seam a walk-up ends in, measured against its ZMP gate) leaves them to the
        # stance terms, which put the soles flat on the floor
        held = tuple(bool(tg.stance[s]) and not tg.foot_xy_free for s in range(2))
        self._skip = self._settle_skip.get(held) if self._settling else None
        self._balance_on = self.support is not None and all(held)
        self._root_z_max = float(tg.root_z_max)

    def _set_pass(self, p: int, tg: FrameTargets) -> None:
        """Term costs of pass ``p`` (0: orientation first, 1: position refinement)."""
        c = self.stack.cost
        for i, f in enumerate(self.frames):
            if self.rot_term[i] >= 0:
                c[self.rot_term[i]] = f.rot[p]
            if self.rel_term[i] >= 0:
                c[self.rel_term[i]] = f.pos[p] if p == 1 else 0.0
        w_root = self.frames[self.root_index].pos[p]
        c[self.root_term] = (w_root, w_root, w_root if self.cfg.root_height == "target" else 0.0)
        wp, wr = self._w_stance
        for s in range(2):
            on = bool(tg.stance[s])
            wxy = 0.0 if tg.foot_xy_free else wp
            h = float(tg.foot_hold[s])
            c[self.foot_pos[s]] = (wxy, wxy, wp * h) if on else 0.0
            c[self.foot_rot[s]] = wr * h if on and not tg.foot_xy_free else 0.0
            touch = bool(tg.contact[s])
            c[self.palm_pos[s]] = self._w_palm[0] if (touch and p == 1) else 0.0
            c[self.palm_dir[s]] = self._w_palm[1] if touch else 0.0

    # ------------------------------------------------------------------ solving
    def joint_bounds(self) -> tuple[F64, F64]:
        """Bounds on the active-DoF step from the joint ranges (mink ``ConfigurationLimit``:
        ``gain * (q_min - q) <= dq <= gain * (q_max - q)`` on hinges) and the frame's pelvis height bound
        (``FrameTargets.root_z_max``: the root's world-z step may not take it above; otherwise the root is
        unbounded)."""
        q = self.configuration.data.qpos
        n = self.act.size
        lb = np.full(n, -np.inf)
        ub = np.full(n, np.inf)
        if np.isfinite(self._root_z_max):  # free-joint dq[2] is the world z velocity
            ub[2] = self._root_z_max - q[2]
        qb = q[self._lim_qpos]
        lb[6:] = self.climit.gain * (self._lim_lo - qb)
        ub[6:] = self.climit.gain * (self._lim_hi - qb)
        return lb, ub

    def _diagonal(self) -> list[tuple[F64, F64]]:
        q = self.configuration.data.qpos
        diag = [(self.w_damping, self._zero_nv)]
        if self.q_pred is not None:
            mujoco.mj_differentiatePos(self.model, self._e_accel, 1.0, self.q_pred, q)
            diag.append((self.w_accel, self._e_accel))
        if self.q_hold is not None:
            mujoco.mj_differentiatePos(self.model, self._e_vel, 1.0, self.q_hold, q)
            diag.append((self.w_velocity, self._e_vel))
        self._e_post[self.ikm.body_dofs] = q[self.ikm.body_qpos] - self.posture_target
        diag.append((self.w_posture, self._e_post))
        return diag

    def _step(self, lb_v: F64, ub_v: F64, moved: F64, trust: float = 1.0) -> tuple[float, bool, float, int]:
        """One QP step (trust region scaled by ``trust``); returns (max |dq|, ok, max slack, collision rows)."""
        cfg = self.configuration
        W, e = self.stack.residual(cfg.data)
        H, c = qp.assemble_objective(W, e, self.act, self.cfg.lm_damping, self._diagonal())
        lb, ub = self.joint_bounds()
        lb = np.maximum(np.maximum(lb, lb_v - moved), -trust * self._trust)
        ub = np.minimum(np.minimum(ub, ub_v - moved), trust * self._trust)
        ub[2] = max(ub[2], lb[2])  # a pelvis above its cap comes down as fast as the step limits allow
        if self.collision is not None:
            rows = self.collision.rows(cfg.data, self.act, skip=self._skip)
            A, b = rows.A, rows.b
        else:
            A, b = np.zeros((0, self.act.size)), np.zeros(0)
        k_col = b.size
        if self._balance_on:
            A2, b2 = self.support.rows(cfg.data, self.act)
            A, b = np.vstack([A, A2]), np.concatenate([b, b2])
        res = qp.solve(H, c, lb, ub, A, b, *self._rho)
        if not res.ok:
            return 0.0, False, 0.0, k_col
        self._dq[:] = 0.0
        self._dq[self.act] = res.dq
        mujoco.mj_integratePos(self.model, cfg.data.qpos, self._dq, 1.0)
        cfg.update()
        moved += res.dq
        return float(np.abs(res.dq).max()), True, float(res.slack[:k_col].max(initial=0.0)), k_col

    def solve(self, tg: FrameTargets, settle: bool = False) -> FrameResult:
        """Solve one frame from the current state (warm start). ``settle``: first frame of a motion
        (many steps, no speed limits, no acceleration term)."""
        self._settling = settle
        self._set_targets(tg)
        # like the acceleration term, from the third frame on: the second frame moves freely off the
        # settled first one (the seam a walk-up ends in takes its velocity from them)
        self.q_hold = None if settle or self._q_prev2 is None else self._q_prev
        if settle or self._q_prev is None:
            self.q_pred = None
            lb_v = np.full(self.act.size, -np.inf)
            ub_v = np.full(self.act.size, np.inf)
        else:
            if self._q_prev2 is not None:
                self.q_pred = self._predict(self._q_prev, self._q_prev2)
            lb_v, ub_v = -self.vmax * self.dt, self.vmax * self.dt
        moved = np.zeros(self.act.size)
        iters = failed = rows_max = 0
        slack_max = 0.0
        plan = [(0, self.cfg.pass1_iters, 0.0, self.cfg.pass1_step_scale),
                (1, self.cfg.pass2_iters, self.cfg.pass2_tol, 1.0)]
        if settle:
            plan = [(0, self.cfg.settle_iters // 3, self.cfg.settle_tol, 1.0),
                    (1, self.cfg.settle_iters, self.cfg.settle_tol, 1.0)]
        for p, n, tol, trust in plan:
            self._set_pass(p, tg)
            for _ in range(n):
                step, ok, sl, k = self._step(lb_v, ub_v, moved, trust)
                iters += 1
                failed += not ok
                slack_max = max(slack_max, sl)
                rows_max = max(rows_max, k)
                if not ok or step < tol:
                    break
        q = self.qpos
        self._q_prev2 = None if settle else self._q_prev  # a settled first frame starts the history
        self._q_prev = q.copy()
        return FrameResult(qpos=q, ok=failed == 0, iters=iters, failed_steps=failed, slack_max=slack_max,
                           rows_max=rows_max)

    def _predict(self, q1: F64, q2: F64) -> F64:
        """Constant-velocity prediction ``q1 (+) (q1 (-) q2)`` (acceleration term target)."""
        v = np.empty(self.model.nv)
        mujoco.mj_differentiatePos(self.model, v, 1.0, q2, q1)
        q = q1.copy()
        mujoco.mj_integratePos(self.model, q, v, 1.0)
        return q

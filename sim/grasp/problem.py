"""The per-frame grasp refinement NLP, built once with casadi ``nlpsol`` (IPOPT) and reused.

Decision variables ``x`` (26, rad, ``sim.grasp.chain.X_NAMES``): both arms' 7
joints and the 12 actuated finger joints. Everything that changes from frame
to frame is a parameter (world frame, metres):

====================  ===========================================================
``torso_p, torso_R``  torso pose from the (fixed) pelvis, legs and waist
``x_ik``              the IK arm pose and the IK fingers
``x_prev, w_prev``    previous frame's output and a 0/1 switch (smoothness)
``tgt, nrm, c``       fingertip surface targets, outward normals, labels (10)
``hand_on``           per hand: 1 if any of its fingertips is labelled
``F, Tq``             generator forces / torsion torques of the friction cones at
                      the targets (``sim.grasp.wrench.force_generators``)
``centre``            object centre
====================  ===========================================================

Objective (``ProblemConfig`` weights)::

    L = la sum_k c_k |p_k - p_bar_k|_eps - lq Q_hat(p; F, c) + lp sum_k [-(p_k - p_bar_k).n_k]_+
        + lc sum_{capsule ends j of finger k} [r_j - (p_j - p_bar_k).n_k]_+   (not the end at the tip)
        + w_arm |x_arm - x_arm_ik|^2 + w_smooth w_prev |x - x_prev|^2
        + w_relax sum_hands (1 - hand_on) |a - a_relax|^2 + w_finger |a - a_ik|^2
        + w_coll ([r_hh - |palm_l - palm_r|]_+^2 + sum_palms [r_ht - |palm - torso_c|]_+^2)

with joint limits as variable bounds. ``|.|_eps`` and ``[.]_+`` are smoothed
(``eps``). Palm proxies are the palm-centre sites; the torso proxy is a sphere at
``torso_offset`` in the torso frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import mujoco
import numpy as np
from numpy.typing import NDArray

from sim.grasp.chain import NX, X_NAMES, ArmHandChain, finger_capsule_points
from sim.grasp.wrench import FrictionModel, qhat_casadi
from sim.robot import names
from sim.robot.inspire_hand import ACTUATED_RANGES

__all__ = ["ProblemConfig", "SolveResult", "GraspProblem", "relaxed_fingers"]

F64 = NDArray[np.float64]
K = len(names.FINGERTIP_SITES)  # 10
N_ARM = len(names.ARM_JOINTS)  # 14


def relaxed_fingers(curl: float = 0.15) -> F64:
    """Relaxed actuated finger pose (12, rad): thumb open, fingers ``curl`` of their range."""
    a = np.array([lo + curl * (hi - lo) for lo, hi in ACTUATED_RANGES])
    a[:2] = 0.0
    return np.concatenate([a, a])


@dataclass(frozen=True)
class ProblemConfig:
    """Weights (see the module docstring) and IPOPT settings."""

    la: float = 50.0
    lq: float = 1.0
    lp: float = 1000.0
    lc: float = 0.0
    w_arm: float = 1.0
    w_smooth: float = 2.0
    w_relax: float = 0.5
    w_finger: float = 0.01
    w_coll: float = 1e3
    r_hh: float = 0.12
    r_ht: float = 0.2
    torso_offset: tuple[float, float, float] = (0.05, 0.0, 0.2)
    eps: float = 1e-3
    tip_exclusion: float = 0.015
    object_size: float = 0.25
    friction: FrictionModel = field(default_factory=FrictionModel)
    max_iter: int = 20
    tol: float = 1e-5
    hessian: str = "limited-memory"


@dataclass(frozen=True)
class SolveResult:
    x: F64
    ok: bool
    status: str
    iterations: int
    qhat: float


class GraspProblem:
    """Build once (``GraspProblem(model, cfg)``), then ``solve(...)`` per frame."""

    def __init__(self, model: mujoco.MjModel, cfg: ProblemConfig | None = None) -> None:
        self.cfg = cfg = cfg or ProblemConfig()
        fm = cfg.friction
        g = fm.per_contact
        caps, cap_finger, cap_r = [], [], []
        for k, tip in enumerate(names.FINGERTIP_SITES):
            side = names.SIDES[k // 5]
            sid = model.site(tip).id
            tip_body, tip_off = model.body(int(model.site_bodyid[sid])).name, model.site_pos[sid]
            for body, off, rad in finger_capsule_points(model, side, names.HAND_LOCAL_FINGERTIPS[k % 5][: -len("_tip")]):
                if body == tip_body and np.linalg.norm(np.asarray(off) - tip_off) < cfg.tip_exclusion:
                    continue  # the capsule end at the tip: the tip itself is held on the surface
                caps.append((body, off)), cap_finger.append(k), cap_r.append(rad)
        self.chain = ArmHandChain.build(model, names.FINGERTIP_SITES + names.PALM_SITES, (), tuple(caps))
        x = ca.SX.sym("x", NX)
        tp, tr = ca.SX.sym("torso_p", 3), ca.SX.sym("torso_R", 3, 3)
        x_ik, x_prev, w_prev = ca.SX.sym("x_ik", NX), ca.SX.sym("x_prev", NX), ca.SX.sym("w_prev")
        tgt, nrm, c = ca.SX.sym("tgt", 3, K), ca.SX.sym("nrm", 3, K), ca.SX.sym("c", K)
        hand_on = ca.SX.sym("hand_on", 2)
        forces, torsion = ca.SX.sym("F", 3, K * g), ca.SX.sym("Tq", 3, K * g)
        centre = ca.SX.sym("centre", 3)
        pars = [tp, ca.vec(tr), x_ik, x_prev, w_prev, ca.vec(tgt), ca.vec(nrm), c, hand_on,
                ca.vec(forces), ca.vec(torsion), centre]
        self._sizes = [int(p.numel()) for p in pars]
        p_all = ca.vertcat(*pars)

        pts = self.chain.fk(x, tp, tr)
        tips, palms, cap_pts = pts[:, :K], pts[:, K:K + 2], pts[:, K + 2:]
        e = cfg.eps
        d = tips - tgt
        dist = ca.sqrt(ca.sum1(d * d) + e * e)  # (1, K)
        pen = -ca.sum1(d * nrm)  # > 0 inside the tangent half-space
        pen_plus = 0.5 * (pen + ca.sqrt(pen * pen + e * e))
        # finger capsules against the tangent plane of their finger's target (flat faces)
        cap_pen = ca.DM(cap_r).T - ca.sum1((cap_pts - tgt[:, cap_finger]) * nrm[:, cap_finger])
        cap_plus = 0.5 * (cap_pen + ca.sqrt(cap_pen * cap_pen + e * e))
        q_hat = qhat_casadi(tips, forces, torsion, c, centre, cfg.object_size, fm)
        a, a_ik = x[N_ARM:], x_ik[N_ARM:]
        relax = ca.DM(relaxed_fingers())
        hand_w = ca.vertcat(ca.repmat(1 - hand_on[0], 6, 1), ca.repmat(1 - hand_on[1], 6, 1))

        def hinge2(r, dd):
            v = r - dd
            return (0.5 * (v + ca.sqrt(v * v + e * e))) ** 2

        torso_c = tp + tr @ ca.DM(cfg.torso_offset)
        coll = hinge2(cfg.r_hh, ca.norm_2(palms[:, 0] - palms[:, 1]))
        for i in range(2):
            coll += hinge2(cfg.r_ht, ca.norm_2(palms[:, i] - torso_c))
        obj = (cfg.la * ca.dot(c, dist.T) - cfg.lq * q_hat + cfg.lp * ca.sum2(pen_plus) + cfg.lc * ca.sum2(cap_plus)
               + cfg.w_arm * ca.sumsqr(x[:N_ARM] - x_ik[:N_ARM]) + cfg.w_smooth * w_prev * ca.sumsqr(x - x_prev)
               + cfg.w_relax * ca.sum1(hand_w * (a - relax) ** 2) + cfg.w_finger * ca.sumsqr(a - a_ik)
               + cfg.w_coll * coll)
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": cfg.max_iter,
                "ipopt.tol": cfg.tol, "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5,
                "ipopt.hessian_approximation": cfg.hessian, "ipopt.mu_strategy": "adaptive",
                "ipopt.warm_start_init_point": "yes", "error_on_fail": False}
        self.solver = ca.nlpsol("refine_grasp", "ipopt", {"x": x, "p": p_all, "f": obj}, opts)
        self.qhat_fn = ca.Function("qhat", [x, p_all], [q_hat])
        self.tips_fn = ca.Function("tips", [x, p_all], [tips, palms])
        self.n_capsule_points = len(caps)
        lo, hi = [], []
        for n in X_NAMES[:N_ARM]:
            r = model.jnt_range[model.joint(n).id]
            lo.append(r[0]), hi.append(r[1])
        for lo_a, hi_a in ACTUATED_RANGES * 2:
            lo.append(lo_a), hi.append(hi_a)
        self.lbx, self.ubx = np.array(lo), np.array(hi)
        self.builds = 1  # the NLP is built exactly once per instance

    def params(self, torso_p: F64, torso_R: F64, x_ik: F64, x_prev: F64, w_prev: float, tgt: F64, nrm: F64,
               c: F64, forces: F64, torsion: F64, centre: F64) -> F64:
        """Pack one frame's parameters; ``tgt``, ``nrm`` (K, 3), ``forces``/``torsion`` (K, G, 3)."""
        c = np.asarray(c, dtype=np.float64)
        hand_on = np.array([c[:5].max(), c[5:].max()])
        parts = [torso_p, np.asarray(torso_R).reshape(-1, order="F"), x_ik, x_prev, [w_prev],
                 np.asarray(tgt).T.reshape(-1, order="F"), np.asarray(nrm).T.reshape(-1, order="F"), c, hand_on,
                 np.asarray(forces).reshape(-1, 3).T.reshape(-1, order="F"),
                 np.asarray(torsion).reshape(-1, 3).T.reshape(-1, order="F"), centre]
        p = np.concatenate([np.asarray(v, dtype=np.float64).ravel(order="F") for v in parts])
        assert p.size == sum(self._sizes)
        return p

    def solve(self, p: F64, x0: F64) -> SolveResult:
        """Solve one frame from ``x0``; never raises: failures come back with ``ok=False``."""
        x0 = np.clip(np.asarray(x0, dtype=np.float64), self.lbx, self.ubx)
        try:
            sol = self.solver(x0=x0, p=p, lbx=self.lbx, ubx=self.ubx)
            st = self.solver.stats()
            status = str(st.get("return_status", "unknown"))
            x = np.asarray(sol["x"]).ravel()
            ok = bool(st.get("success", False)) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level",
                                                              "Maximum_Iterations_Exceeded")
            ok = ok and bool(np.all(np.isfinite(x)))
            it = int(st.get("iter_count", -1))
        except RuntimeError as err:  # casadi raises on evaluation errors it cannot recover from
            return SolveResult(x0, False, f"error: {err}", -1, float("nan"))
        if not ok:
            return SolveResult(x0, False, status, it, float("nan"))
        return SolveResult(x, True, status, it, float(self.qhat_fn(x, p)))

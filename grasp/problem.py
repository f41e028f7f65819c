"""The per-frame grasp refinement NLP, built once with casadi ``nlpsol`` (IPOPT) and reused.

Decision variables ``x`` (26, rad, ``grasp.chain.X_NAMES``): both arms' 7
joints and the 12 actuated finger joints. Everything that changes from frame
to frame is a parameter (world frame, metres):

====================  ===========================================================
``torso_p, torso_R``  torso pose from the (fixed) pelvis, legs and waist
``x_ik``              the IK arm pose and the IK fingers
``x_prev, w_prev``    previous frame's output and a 0/1 switch (smoothness)
``tgt, nrm, c``       fingertip surface targets, outward normals, labels (10)
``spt, spn``          per fingertip, the surface plane its penetration is measured
                      against: a surface point and its outward normal (10)
``hand_on``           per hand: 1 if any of its fingertips is labelled
``F, Tq``             generator forces / torsion torques of the friction cones at
                      the targets (``grasp.wrench.force_generators``)
``centre``            object centre
``ptgt, pnrm, pc``    palm-centre surface targets, outward normals, labels (2)
====================  ===========================================================

Objective (``ProblemConfig`` weights)::

    L = la sum_k c_k |p_k - p_bar_k|_eps - lq Q_hat(p; F, c) + lp sum_k [-(p_k - s_k).m_k]_+
        + lc sum_{capsule ends j of finger k} [r_j - (p_j - s_k).m_k]_+   (not the end at the tip)
        + w_arm |x_arm - x_arm_ik|^2 + w_smooth w_prev |x - x_prev|^2
        + w_relax sum_hands (1 - hand_on) |a - a_relax|^2 + w_finger |a - a_ik|^2
        + w_coll ([r_hh - |palm_l - palm_r|]_+^2 + sum_palms [r_ht - |palm - torso_c|]_+^2)
        + sum_palms pc_i (la_palm |(palm_i - ptgt_i).n_i|_eps + la_palm_t |palm_i - ptgt_i|_eps + w_palm_n (1 + z_i.n_i)
                          + lp [-(palm_i - ptgt_i).n_i]_+ + lp sum_ends [r_w - o_w - (w_i - ptgt_i).n_i]_+
                          + lp sum_corners [-(c_i - ptgt_i).n_i]_+)

``z_i`` is palm site i's z axis (the palm normal, out of the palm face), ``w_i``
the end points of the wrist collision capsule (radius ``r_w``), ``c_i`` the four
corners of the palm face (palm collision box). The G1 wrist capsule stands
~1.2 cm proud of the Inspire palm face, so with the palm flat on a face the
capsule would sink into it: it may overlap the target's tangent plane by
``o_w`` = ``wrist_overlap`` (1 cm), the palm tilts by the rest. Palm and wrist
then both bear on the face, a contact ~13 cm long that resists the object's
turning (in the hold trial a wrist kept fully clear, ``o_w`` = 0, let the
palm tilt onto its edge and the object turned: hold rate 0.65 against 0.85 on
sub3_largebox_003). A bimanual lift of a box holds by pressing the palms onto
opposite faces; the palm targets put them there.

``(s_k, m_k)`` is fingertip k's penetration plane (``spt``, ``spn``). By default it
is the tangent plane at its target, which is exact on a flat face; on a curved
surface the tangent plane at one point excludes a half-space that the surface
does not (around a 2.4 cm lamp pole most of the space a wrapping finger needs),
so `grasp.refine` re-solves with each plane moved to the surface point nearest
the solved fingertip (``RefineConfig.replane``): there the plane is the
signed distance's linearisation.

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

from grasp.chain import NX, X_NAMES, ArmHandChain, finger_capsule_points
from grasp.wrench import FrictionModel, qhat_casadi
from models.robot import names
from models.robot.inspire_hand import ACTUATED_RANGES
from spatial.transforms import quat_to_mat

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
    la_palm: float = 200.0
    la_palm_t: float = 50.0
    w_palm_n: float = 5.0
    palm_axis: float = 0.05
    wrist_overlap: float = 0.01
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
    max_iter: int = 22
    tol: float = 1e-5
    hessian: str = "limited-memory"


@dataclass(frozen=True)
class SolveResult:
    x: F64
    ok: bool
    status: str
    iterations: int
    qhat: float


def _finger_capsule_ends(model: mujoco.MjModel, cfg: ProblemConfig) -> tuple[list, list[int], list[float]]:
    """Finger capsule end points (body, offset in the body frame, m) except the ends at the tips, the
    fingertip (0..9) each belongs to, and their radii (m)."""
    caps, cap_finger, cap_r = [], [], []
    for k, tip in enumerate(names.FINGERTIP_SITES):
        side = names.SIDES[k // 5]
        sid = model.site(tip).id
        tip_body, tip_off = model.body(int(model.site_bodyid[sid])).name, model.site_pos[sid]
        for body, off, rad in finger_capsule_points(model, side, names.HAND_LOCAL_FINGERTIPS[k % 5][: -len("_tip")]):
            if body == tip_body and np.linalg.norm(np.asarray(off) - tip_off) < cfg.tip_exclusion:
                continue  # the capsule end at the tip: the tip itself is held on the surface
            caps.append((body, off)), cap_finger.append(k), cap_r.append(rad)
    return caps, cap_finger, cap_r


def _palm_points(model: mujoco.MjModel, cfg: ProblemConfig) -> tuple[list, list[float]]:
    """Points (body, offset in the body frame, m) of both hands: the palm-normal points, then both end
    points of each wrist collision capsule, then the four corners of each palm face; and the wrist
    capsules' radii (m, one per end point)."""
    extra, r_w = [], []
    for site in names.PALM_SITES:  # palm-normal points
        sid = model.site(site).id
        z = quat_to_mat(model.site_quat[sid])[:, 2]
        extra.append((model.body(int(model.site_bodyid[sid])).name, tuple(model.site_pos[sid] + cfg.palm_axis * z)))
    for side in names.SIDES:  # both end points of the wrist collision capsule
        gid = model.geom(f"{side}_wrist_collision").id
        axis = quat_to_mat(model.geom_quat[gid])[:, 2] * model.geom_size[gid, 1]
        for sgn in (-1.0, 1.0):
            extra.append((model.body(int(model.geom_bodyid[gid])).name, tuple(model.geom_pos[gid] + sgn * axis)))
        r_w += [float(model.geom_size[gid, 0])] * 2
    for side in names.SIDES:  # the four corners of the palm face (palm box collision geom)
        gid = model.geom(names.hand_name(side, "palm_collision")).id
        rot, half = quat_to_mat(model.geom_quat[gid]), model.geom_size[gid]
        site_local = rot.T @ (model.site_pos[model.site(names.hand_name(side, names.HAND_LOCAL_PALM_SITE)).id]
                              - model.geom_pos[gid])
        face = int(np.argmax(np.abs(site_local) / half))  # the face the palm-centre site lies on
        ax = [i for i in range(3) if i != face]
        for a in (-1.0, 1.0):
            for b in (-1.0, 1.0):
                corner = np.empty(3)
                corner[face] = np.sign(site_local[face]) * half[face]
                corner[ax[0]], corner[ax[1]] = a * half[ax[0]], b * half[ax[1]]
                extra.append((model.body(int(model.geom_bodyid[gid])).name, tuple(model.geom_pos[gid] + rot @ corner)))
    return extra, r_w


def _variable_bounds(model: mujoco.MjModel) -> tuple[F64, F64]:
    """Lower and upper bounds (26, rad) of ``x``: the arm joints' MJCF ranges, the actuated fingers' ranges."""
    lo, hi = [], []
    for n in X_NAMES[:N_ARM]:
        r = model.jnt_range[model.joint(n).id]
        lo.append(r[0]), hi.append(r[1])
    for lo_a, hi_a in ACTUATED_RANGES * 2:
        lo.append(lo_a), hi.append(hi_a)
    return np.array(lo), np.array(hi)


@dataclass(frozen=True)
class _Parameters:
    """The NLP's symbolic parameters (the module docstring's table)."""

    tp: ca.SX
    tr: ca.SX
    x_ik: ca.SX
    x_prev: ca.SX
    w_prev: ca.SX
    tgt: ca.SX
    nrm: ca.SX
    c: ca.SX
    spt: ca.SX
    spn: ca.SX
    hand_on: ca.SX
    forces: ca.SX
    torsion: ca.SX
    centre: ca.SX
    ptgt: ca.SX
    pnrm: ca.SX
    pc: ca.SX

    @classmethod
    def symbols(cls, generators: int) -> _Parameters:
        """Fresh symbols; ``generators`` friction-cone generators per contact."""
        return cls(ca.SX.sym("torso_p", 3), ca.SX.sym("torso_R", 3, 3), ca.SX.sym("x_ik", NX), ca.SX.sym("x_prev", NX),
                   ca.SX.sym("w_prev"), ca.SX.sym("tgt", 3, K), ca.SX.sym("nrm", 3, K), ca.SX.sym("c", K),
                   ca.SX.sym("spt", 3, K), ca.SX.sym("spn", 3, K), ca.SX.sym("hand_on", 2),
                   ca.SX.sym("F", 3, K * generators), ca.SX.sym("Tq", 3, K * generators), ca.SX.sym("centre", 3),
                   ca.SX.sym("ptgt", 3, 2), ca.SX.sym("pnrm", 3, 2), ca.SX.sym("pc", 2))

    def vectors(self) -> list[ca.SX]:
        """The parameters as column vectors, in the packing order of :meth:`GraspProblem.params`."""
        return [self.tp, ca.vec(self.tr), self.x_ik, self.x_prev, self.w_prev, ca.vec(self.tgt), ca.vec(self.nrm),
                self.c, ca.vec(self.spt), ca.vec(self.spn), self.hand_on, ca.vec(self.forces), ca.vec(self.torsion),
                self.centre, ca.vec(self.ptgt), ca.vec(self.pnrm), self.pc]


@dataclass(frozen=True)
class _Terms:
    """The objective and the expressions the problem evaluates after a solve."""

    objective: ca.SX
    q_hat: ca.SX
    tips: ca.SX
    palms: ca.SX
    palm_dist: ca.SX
    palm_align: ca.SX
    palm_pen: ca.SX
    tip_pen: ca.SX


def _objective(cfg: ProblemConfig, chain: ArmHandChain, x: ca.SX, p: _Parameters, n_caps: int, cap_finger: list[int],
               cap_r: list[float], r_w: list[float]) -> _Terms:
    """The objective ``L`` of the module docstring at ``x`` for the parameters ``p``."""
    fm = cfg.friction
    pts = chain.fk(x, p.tp, p.tr)
    nc = n_caps
    tips, palms, cap_pts = pts[:, :K], pts[:, K:K + 2], pts[:, K + 2:K + 2 + nc]
    palm_z, wrists = pts[:, K + 2 + nc:K + 4 + nc], pts[:, K + 4 + nc:K + 8 + nc]  # 2 wrist ends per side
    corners = pts[:, K + 8 + nc:K + 16 + nc]  # 4 per palm, left then right
    e = cfg.eps
    tgt, c = p.tgt, p.c
    d = tips - tgt
    dist = ca.sqrt(ca.sum1(d * d) + e * e)  # (1, K)
    pen = -ca.sum1((tips - p.spt) * p.spn)  # > 0 behind the penetration plane
    pen_plus = 0.5 * (pen + ca.sqrt(pen * pen + e * e))
    # finger capsules against their finger's penetration plane
    cap_pen = ca.DM(cap_r).T - ca.sum1((cap_pts - p.spt[:, cap_finger]) * p.spn[:, cap_finger])
    cap_plus = 0.5 * (cap_pen + ca.sqrt(cap_pen * cap_pen + e * e))
    q_hat = qhat_casadi(tips, p.forces, p.torsion, c, p.centre, cfg.object_size, fm)
    a, a_ik = x[N_ARM:], p.x_ik[N_ARM:]
    relax = ca.DM(relaxed_fingers())
    hand_w = ca.vertcat(ca.repmat(1 - p.hand_on[0], 6, 1), ca.repmat(1 - p.hand_on[1], 6, 1))

    def hinge2(r, dd):
        v = r - dd
        return (0.5 * (v + ca.sqrt(v * v + e * e))) ** 2

    torso_c = p.tp + p.tr @ ca.DM(cfg.torso_offset)
    coll = hinge2(cfg.r_hh, ca.norm_2(palms[:, 0] - palms[:, 1]))
    for i in range(2):
        coll += hinge2(cfg.r_ht, ca.norm_2(palms[:, i] - torso_c))

    def plus(v):
        return 0.5 * (v + ca.sqrt(v * v + e * e))

    ptgt, pnrm = p.ptgt, p.pnrm
    dp = palms - ptgt
    palm_dist = ca.sqrt(ca.sum1(dp * dp) + e * e)
    dn = ca.sum1(dp * pnrm)
    palm_gap = ca.sqrt(dn * dn + e * e)  # distance to the target's tangent plane
    palm_align = 1 + ca.sum1((palm_z - palms) * pnrm) / cfg.palm_axis  # 0 when the palm faces -n
    wt, wn = ca.repmat(ptgt, 2, 1).reshape((3, 4)), ca.repmat(pnrm, 2, 1).reshape((3, 4))
    wrist_pen = plus(ca.DM(r_w).T - cfg.wrist_overlap - ca.sum1((wrists - wt) * wn))
    palm_pen = plus(-ca.sum1(dp * pnrm)) + wrist_pen[0::2] + wrist_pen[1::2]
    for i in range(2):
        cn = corners[:, 4 * i:4 * i + 4]
        palm_pen[i] += ca.sum2(plus(-ca.sum1((cn - ptgt[:, i]) * pnrm[:, i])))
    palm_term = ca.dot(p.pc, (cfg.la_palm * palm_gap + cfg.la_palm_t * palm_dist + cfg.w_palm_n * palm_align
                              + cfg.lp * palm_pen).T)
    x_ik, x_prev = p.x_ik, p.x_prev
    obj = (palm_term + cfg.la * ca.dot(c, dist.T) - cfg.lq * q_hat + cfg.lp * ca.sum2(pen_plus)
           + cfg.lc * ca.sum2(cap_plus)
           + cfg.w_arm * ca.sumsqr(x[:N_ARM] - x_ik[:N_ARM]) + cfg.w_smooth * p.w_prev * ca.sumsqr(x - x_prev)
           + cfg.w_relax * ca.sum1(hand_w * (a - relax) ** 2) + cfg.w_finger * ca.sumsqr(a - a_ik)
           + cfg.w_coll * coll)
    return _Terms(obj, q_hat, tips, palms, palm_dist, palm_align, palm_pen, pen)


class GraspProblem:
    """Build once (``GraspProblem(model, cfg)``), then ``solve(...)`` per frame."""

    def __init__(self, model: mujoco.MjModel, cfg: ProblemConfig | None = None) -> None:
        self.cfg = cfg = cfg or ProblemConfig()
        caps, cap_finger, cap_r = _finger_capsule_ends(model, cfg)
        extra, r_w = _palm_points(model, cfg)
        self.chain = ArmHandChain.build(model, names.FINGERTIP_SITES + names.PALM_SITES, (), tuple(caps) + tuple(extra))
        x = ca.SX.sym("x", NX)
        p = _Parameters.symbols(cfg.friction.per_contact)
        pars = p.vectors()
        self._sizes = [int(v.numel()) for v in pars]
        p_all = ca.vertcat(*pars)
        t = _objective(cfg, self.chain, x, p, len(caps), cap_finger, cap_r, r_w)
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": cfg.max_iter,
                "ipopt.tol": cfg.tol, "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5,
                "ipopt.hessian_approximation": cfg.hessian, "ipopt.mu_strategy": "adaptive",
                "ipopt.warm_start_init_point": "yes", "error_on_fail": False}
        self.solver = ca.nlpsol("refine_grasp", "ipopt", {"x": x, "p": p_all, "f": t.objective}, opts)
        self.qhat_fn = ca.Function("qhat", [x, p_all], [t.q_hat])
        self.tips_fn = ca.Function("tips", [x, p_all], [t.tips, t.palms])
        self.palm_fn = ca.Function("palm", [x, p_all], [t.palm_dist, t.palm_align, t.palm_pen])
        self.tip_pen_fn = ca.Function("tip_pen", [x, p_all], [t.tip_pen])  # (1, K) m behind each plane
        self.n_capsule_points = len(caps)
        self.lbx, self.ubx = _variable_bounds(model)
        self.builds = 1  # the NLP is built exactly once per instance

    def params(self, torso_p: F64, torso_R: F64, x_ik: F64, x_prev: F64, w_prev: float, tgt: F64, nrm: F64,
               c: F64, forces: F64, torsion: F64, centre: F64, palm_tgt: F64 | None = None,
               palm_nrm: F64 | None = None, palm_c: F64 | None = None, pen_pt: F64 | None = None,
               pen_nrm: F64 | None = None) -> F64:
        """Pack one frame's parameters; ``tgt``, ``nrm`` (K, 3), ``forces``/``torsion`` (K, G, 3);
        palm targets/normals (2, 3) and labels (2,) (default: no palm target); the fingertips' penetration
        planes ``pen_pt``, ``pen_nrm`` (K, 3; default: the tangent planes at the targets)."""
        c = np.asarray(c, dtype=np.float64)
        pen_pt = np.asarray(tgt if pen_pt is None else pen_pt)
        pen_nrm = np.asarray(nrm if pen_nrm is None else pen_nrm)
        palm_tgt = np.zeros((2, 3)) if palm_tgt is None else np.asarray(palm_tgt)
        palm_nrm = np.zeros((2, 3)) if palm_nrm is None else np.asarray(palm_nrm)
        palm_c = np.zeros(2) if palm_c is None else np.asarray(palm_c, dtype=np.float64)
        hand_on = np.array([c[:5].max(), c[5:].max()])
        parts = [torso_p, np.asarray(torso_R).reshape(-1, order="F"), x_ik, x_prev, [w_prev],
                 np.asarray(tgt).T.reshape(-1, order="F"), np.asarray(nrm).T.reshape(-1, order="F"), c,
                 pen_pt.T.reshape(-1, order="F"), pen_nrm.T.reshape(-1, order="F"), hand_on,
                 np.asarray(forces).reshape(-1, 3).T.reshape(-1, order="F"),
                 np.asarray(torsion).reshape(-1, 3).T.reshape(-1, order="F"), centre,
                 palm_tgt.T.reshape(-1, order="F"), palm_nrm.T.reshape(-1, order="F"), palm_c]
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

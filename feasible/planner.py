"""Receding-horizon sampling planner (MPPI) over residuals on a reference's PD targets.

Per replanning step (every ``knot_steps`` control steps, 0.1 s by default):

1. the decision variables are residuals on the 29 body-joint PD targets at
   ``horizon_knots`` spline knots ``knot_steps`` control steps apart (linear
   between knots, held after the last), added to the base targets: the
   reference's inverse-dynamics feed-forward targets (`feasible.feedforward`)
   with the squeeze of expected hand contacts (`feasible.squeeze`); fingers
   follow the base targets;
2. ``iterations`` rounds of MPPI: ``samples`` noisy copies of the mean
   (Gaussian, per-joint-group ``noise``, annealed by ``anneal`` per round; the
   first sample is the mean itself) are rolled out on the environment model
   from the executed state (`feasible.rollouts`), scored by `feasible.cost`,
   and averaged with weights ``exp(-(c - c_min) / lambda)`` over the best
   ``elite_frac`` of them, ``lambda = temperature * (c_elite_max - c_min)``;
3. the better of the final mean and the best sample is executed for
   ``execute_knots`` knots, on the same model, from the same state, with the
   same targets (rounded to float32, as the environment stores them): the
   executed trajectory is what a rollout of those targets gives, bit for bit;
4. the mean is shifted by the executed knots (warm start of the next step).

Recovery: when the executed state drifts past ``recovery.trigger_*`` from the
reference (or the best plan already fails within its horizon), the planner
backs up ``backtrack_knots`` knots and replans that stretch with more samples
and more noise (``sample_growth``, ``noise_growth`` per retry), at most
``max_retries`` times per stretch of ``backtrack_knots`` knots; then it goes on
with what it has.
It stops when the reference ends or when the executed state breaks a failure
threshold of the cost (the environment's terminations) with no retry left.

Everything is seeded (``seed``): the same target and config give the same plan.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from feasible.cost import CostContext, CostTerm, default_cost, evaluate, failure, hand_touching
from feasible.execution import Execution, f32, initial_state
from feasible.feedforward import FeedforwardConfig, feedforward_targets, stance_feet
from feasible.rollouts import PlanningModel, Rollouts, SensorView, planning_model
from feasible.squeeze import SqueezeConfig, contact_ramp, squeeze_offsets
from feasible.target import PlanTarget
from models.robot import names

__all__ = ["NoiseConfig", "RecoveryConfig", "PlannerConfig", "PlanResult", "Planner", "initial_state"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]
N_BODY = len(names.BODY_JOINTS)
_LEGS, _WAIST = slice(0, 12), slice(12, 15)


@dataclass(frozen=True)
class NoiseConfig:
    """Standard deviation (rad) of the knot residuals per joint group."""

    legs: float = 0.10
    waist: float = 0.05
    arms: float = 0.05

    def sigma(self) -> F64:
        s = np.full(N_BODY, self.arms)
        s[_LEGS], s[_WAIST] = self.legs, self.waist
        return s


@dataclass(frozen=True)
class RecoveryConfig:
    """trigger_pelvis_m / trigger_object_m: executed errors (m) that trigger a backtrack;
    backtrack_knots: how far back (knots); max_retries: per backtrack point; sample_growth /
    noise_growth: per retry."""

    trigger_pelvis_m: float = 0.12
    trigger_object_m: float = 0.15
    backtrack_knots: int = 5
    max_retries: int = 3
    sample_growth: float = 2.0
    noise_growth: float = 1.5


@dataclass(frozen=True)
class PlannerConfig:
    samples: int = 64
    iterations: int = 2
    knot_steps: int = 5
    horizon_knots: int = 8
    execute_knots: int = 1
    temperature: float = 0.5
    elite_frac: float = 0.2
    anneal: float = 0.6
    threads: int = 2
    seed: int = 0
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    feedforward: FeedforwardConfig = field(default_factory=FeedforwardConfig)
    squeeze: SqueezeConfig = field(default_factory=SqueezeConfig)
    #: weight of the residuals' own cost, per rad^2 summed over knots and joints (keeps them near zero
    #: where tracking does not need them: without it the shifted mean drifts like a random walk)
    residual_weight: float = 0.5
    #: the hand-object term's weight ramps from 0 to 1 over this long before a contact (and back after it)
    hand_ramp_s: float = 0.3
    #: cost weights overriding `feasible.cost.default_cost` (name -> weight; 0 removes a term)
    cost_weights: dict[str, float] = field(default_factory=dict)

    def cost_terms(self) -> dict[str, CostTerm]:
        terms = default_cost()
        unknown = sorted(set(self.cost_weights) - set(terms))
        if unknown:
            raise ValueError(f"unknown cost terms {unknown} (known: {sorted(terms)})")
        for k, w in self.cost_weights.items():
            terms[k] = CostTerm(terms[k].func, float(w), terms[k].params)
        return terms


@dataclass
class PlanResult:
    """The executed plan, one row per control step ``0..frames-1`` (frame 0 = the start state).

    ctrl[t]: the PD targets applied from step ``t-1`` to ``t`` (``ctrl[0]``: at the start), float32
    values; qpos/qvel: the full model state (robot, then the object's free joint); sensordata: the
    environment model's sensors (hand-link and foot contact sensors); link_pos/link_quat: tracked
    links (world). ``frames`` < the target's when the plan stopped early (``failed_at``, ``reason``).
    """

    unit: str
    ctrl: F64
    qpos: F64
    qvel: F64
    sensordata: F64
    link_pos: F64
    link_quat: F64
    base_ctrl: F64
    frames: int
    target_frames: int
    retries: int
    plan_seconds: float
    physics_steps: int
    failed_at: int | None = None
    reason: str = ""
    history: list[dict] = field(default_factory=list)

    @property
    def completed(self) -> bool:
        return self.frames >= self.target_frames


class Planner:
    """Plans one `PlanTarget` (module docstring)."""

    def __init__(self, cfg: PlannerConfig | None = None) -> None:
        self.cfg = cfg or PlannerConfig()
        self.terms = self.cfg.cost_terms()
        self._target_cache: tuple[PlanTarget, dict[str, NDArray]] | None = None

    # ---- pieces --------------------------------------------------------------------
    def base_targets(self, pm: PlanningModel, target: PlanTarget) -> F64:
        """Feed-forward targets with the squeeze, clipped to the actuator ranges, float32 values."""
        from env.model import EnvModel

        em = EnvModel(pm.object_name, pm.model, pm.index)
        ff = feedforward_targets(em, target, self.cfg.feedforward)
        u = ff.targets + squeeze_offsets(pm, target, self.cfg.squeeze)
        lo, hi = pm.index.ctrl_range[:, 0], pm.index.ctrl_range[:, 1]
        return f32(np.clip(u, lo, hi))

    def _reference_com(self, pm: PlanningModel, target: PlanTarget) -> F64:
        m = pm.model
        d = mujoco.MjData(m)
        root = m.body(names.ROOT_LINK).id
        out = np.zeros((target.frames, 3))
        for t in range(target.frames):
            d.qpos[: names.NQ_ROBOT] = target.qpos[t]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            out[t] = d.subtree_com[root]
        return out

    def _controls(self, base: F64, knots: F64, t: int) -> F64:
        """PD targets ``(B, n, 41)`` for control steps ``t+1 .. t+n`` from knot residuals ``(B, H, 29)``."""
        cfg = self.cfg
        k, h = cfg.knot_steps, knots.shape[1]
        n = h * k
        j = np.arange(n)
        i0 = np.minimum(j // k, h - 1)
        i1 = np.minimum(i0 + 1, h - 1)
        a = ((j % k) / k)[None, :, None]
        res = knots[:, i0] * (1.0 - a) + knots[:, i1] * a
        rows = np.minimum(t + 1 + j, len(base) - 1)
        u = np.repeat(base[rows][None], knots.shape[0], axis=0)
        u[..., :N_BODY] += res
        lo, hi = self._lo, self._hi
        return f32(np.clip(u, lo, hi))

    def _per_target(self, target: PlanTarget) -> dict[str, NDArray]:
        """What the cost reads per frame of ``target`` besides the reference itself, computed once per target:
        ``hand_weight`` ``(T, 2)``, the hand-object weights (1 on the frames where the reference expects
        each hand on the object, falling linearly to 0 within ``hand_ramp_s`` of them), and ``stance``
        ``(T, 2)``, the feet it stands on (`feasible.feedforward.stance_feet`)."""
        if self._target_cache is None or self._target_cache[0] is not target:
            frames = int(round(self.cfg.hand_ramp_s * target.fps))
            w = np.stack([contact_ramp(target.hand_expected[:, k], frames) for k in range(2)], axis=1)
            self._target_cache = (target, {"hand_weight": w, "stance": stance_feet(target, self.cfg.feedforward)})
        return self._target_cache[1]

    def _context(self, view: SensorView, target: PlanTarget, com: F64, t: int, n: int, pm: PlanningModel,
                 lost_steps: int) -> CostContext:
        """The cost context of rollouts starting after frame ``t`` (their steps are frames ``t+1 ..``)."""
        rows = np.minimum(t + 1 + np.arange(n), target.frames - 1)
        per = self._per_target(target)
        return CostContext(hand_weight=per["hand_weight"][rows], stance=per["stance"][rows],
                           view=view, root_pos=target.root_pos[rows], root_quat=target.root_quat[rows],
                           link_pos=target.link_pos[rows], joint_pos=target.joint_pos[rows], com=com[rows],
                           object_pos=target.object_pos[rows], object_quat=target.object_quat[rows],
                           hand_expected=target.hand_expected[rows], act_qpos=pm.index.act_qpos,
                           object_qpos=pm.index.object_qpos, contact_adr=pm.index.contact, lost_steps=lost_steps)

    def _executed(self, rec: dict, t0: int, t1: int, target: PlanTarget, com: F64, pm: PlanningModel,
                  lost_steps: int) -> tuple[bool, int]:
        """Whether executed frames ``t0+1 .. t1`` break a termination, and the contact-loss streak after them."""
        sl = slice(t0 + 1, t1 + 1)
        q = np.asarray(rec["qpos"][sl])[None]
        view = SensorView(qpos=q, qvel=np.asarray(rec["qvel"][sl])[None], link_pos=np.asarray(rec["lp"][sl])[None],
                          pelvis_quat=q[..., 3:7], com=np.zeros(q.shape[:-1] + (3,)),
                          sensordata=np.asarray(rec["sens"][sl])[None])
        ctx = self._context(view, target, com, t0, t1 - t0, pm, lost_steps)
        fail = bool(failure(ctx)[0, -1] > 0)
        lost = ctx.hand_expected.any(-1) & ~(ctx.hand_expected & hand_touching(ctx)[0]).any(-1)
        for x in lost:
            lost_steps = (lost_steps + 1) * int(x)
        return fail, lost_steps

    def _weights(self, cost: F64) -> F64:
        """MPPI weights over the elite samples (the best ``elite_frac``): ``exp(-(c - c_min) / lambda)``,
        ``lambda = temperature * (c_elite_max - c_min)``; the rest get none (a few failing rollouts,
        whose cost is of another scale, would otherwise flatten the weights of all the others)."""
        cfg = self.cfg
        n_elite = max(2, int(np.ceil(cfg.elite_frac * len(cost))))
        order = np.argsort(cost)
        elite = order[:n_elite]
        c = cost[elite]
        lam = cfg.temperature * max(float(c[-1] - c[0]), 1e-9)
        w = np.zeros_like(cost)
        w[elite] = np.exp(-(c - c[0]) / lam)
        return w

    # ---- the loop ------------------------------------------------------------------
    def _start(self, target: PlanTarget) -> Execution:
        """Models, base targets and the executed record at frame 0 of ``target``."""
        pm = planning_model(target.object_name)
        ix = pm.index
        self._lo, self._hi = ix.ctrl_range[:, 0], ix.ctrl_range[:, 1]
        base = self.base_targets(pm, target)
        exe = initial_state(pm, target, base[0])
        run = Execution(pm=pm, target=target, base=base, com=self._reference_com(pm, target),
                   rollouts=Rollouts(pm, self.cfg.threads), exe=exe,
                   mean=np.zeros((self.cfg.horizon_knots, N_BODY)))
        run.record(base[0])
        return run

    def _optimise(self, run: Execution, rng: np.random.Generator, sigma0: F64) -> tuple[F64, float, float, int]:
        """MPPI from the executed state: the best knots, their cost and failure cost, and the sample count.

        Leaves the updated mean in ``run.mean``."""
        cfg, rc = self.cfg, self.cfg.recovery
        samples = int(round(cfg.samples * rc.sample_growth ** run.boost))
        sigma = sigma0 * rc.noise_growth ** run.boost
        pm, exe, target, t = run.pm, run.exe, run.target, run.t
        state, warm = pm.state(exe), exe.qacc_warmstart.copy()
        h, n = cfg.horizon_knots, cfg.horizon_knots * cfg.knot_steps
        mean = run.mean
        best_knots, best_cost, best_fail = mean, np.inf, np.inf
        for it in range(cfg.iterations):
            eps = rng.standard_normal((samples, h, N_BODY)) * (sigma * cfg.anneal ** it)
            eps[0] = 0.0
            knots = mean[None] + eps
            view = run.rollouts.run(state, warm, self._controls(run.base, knots, t))
            cost, parts = evaluate(self.terms, self._context(view, target, run.com, t, n, pm, run.lost))
            cost = cost + cfg.residual_weight * np.sum(knots**2, axis=(1, 2))
            i = int(np.argmin(cost))
            if cost[i] < best_cost:
                best_cost, best_knots = float(cost[i]), knots[i].copy()
                best_fail = float(parts.get("failure", np.zeros_like(cost))[i])
            w = self._weights(cost)
            mean = np.einsum("b,bhj->hj", w / w.sum(), knots)
        view = run.rollouts.run(state, warm, self._controls(run.base, mean[None], t))
        cost, parts = evaluate(self.terms, self._context(view, target, run.com, t, n, pm, run.lost))
        cost = cost + cfg.residual_weight * np.sum(mean**2)
        if float(cost[0]) <= best_cost:
            best_knots, best_cost = mean, float(cost[0])
            best_fail = float(parts.get("failure", np.zeros(1))[0])
        run.mean = mean
        return best_knots, best_cost, best_fail, samples

    def _execute(self, run: Execution, knots: F64) -> tuple[int, bool]:
        """Execute the first ``execute_knots`` knots of ``knots`` on the executed state; returns the steps
        taken and whether they broke a termination. Shifts the mean (the next step's warm start)."""
        cfg = self.cfg
        steps = min(cfg.execute_knots * cfg.knot_steps, run.target.frames - 1 - run.t)
        ctrl = self._controls(run.base, knots[None], run.t)[0, :steps]
        m, exe = run.pm.model, run.exe
        for u in ctrl:
            exe.ctrl[:] = u
            mujoco.mj_step(m, exe, run.rollouts.substeps)
            mujoco.mj_kinematics(m, exe)
            run.record(u)
        run.rollouts.physics_steps += steps * run.rollouts.substeps
        fell, run.lost = self._executed(run.rec, run.t, run.t + steps, run.target, run.com, run.pm, run.lost)
        run.t += steps
        shift = cfg.execute_knots
        run.mean = np.concatenate([knots[shift:], np.repeat(knots[-1:], shift, 0)])
        return steps, fell

    def _backtrack(self, run: Execution, e_pelvis: float, e_obj: float) -> bool:
        """Back up ``backtrack_knots`` knots to replan with more samples and noise, if the stretch has a
        retry left (returns whether it backed up)."""
        rc, k, target = self.cfg.recovery, self.cfg.knot_steps, run.target
        back = max(0, len(run.checkpoints) - 1 - rc.backtrack_knots)
        cp = run.checkpoints[back]
        region = cp.t // max(1, rc.backtrack_knots * k)  # retries are counted per stretch of motion
        if run.tries.get(region, 0) >= rc.max_retries:
            return False
        run.tries[region] = run.tries.get(region, 0) + 1
        run.retries += 1
        run.boost = run.tries[region]
        log.info("%s: %.2f s: pelvis %.3f m, object %.3f m off; back to %.2f s (retry %d)",
                 target.unit, run.t / target.fps, e_pelvis, e_obj, cp.t / target.fps, run.boost)
        run.restore(cp)
        del run.checkpoints[back:]
        return True

    def plan(self, target: PlanTarget, time_budget_s: float | None = None) -> PlanResult:
        """Plan ``target`` from its first frame; ``time_budget_s`` stops planning early (a failed plan)."""
        cfg, rc = self.cfg, self.cfg.recovery
        t_start = time.perf_counter()
        rng = np.random.default_rng(cfg.seed)
        sigma0 = cfg.noise.sigma()
        run = self._start(target)
        failed_at, reason = None, ""
        try:
            while run.t < target.frames - 1:
                if time_budget_s is not None and time.perf_counter() - t_start > time_budget_s:
                    failed_at, reason = run.t, f"planning time budget of {time_budget_s:.0f} s spent"
                    break
                run.checkpoint()
                best_knots, best_cost, best_fail, samples = self._optimise(run, rng, sigma0)
                steps, fell = self._execute(run, best_knots)
                e_pelvis, e_obj = run.errors()
                run.history.append({"t": run.t, "cost": best_cost, "pelvis_err_m": e_pelvis,
                                    "object_err_m": e_obj, "samples": samples})
                if run.t // int(target.fps) != (run.t - steps) // int(target.fps):
                    log.info("%s: %.1f / %.1f s planned, pelvis %.3f m, object %.3f m off, %d retries, %.1f s/s",
                             target.unit, run.t / target.fps, target.duration_s, e_pelvis, e_obj, run.retries,
                             (time.perf_counter() - t_start) / (run.t / target.fps))
                drifting = e_pelvis > rc.trigger_pelvis_m or e_obj > rc.trigger_object_m or best_fail > 0
                if (drifting or fell) and self._backtrack(run, e_pelvis, e_obj):
                    continue
                if fell:
                    failed_at, reason = run.t, "a termination of the environment fired"
                    break
                if run.boost and not drifting:
                    run.boost = max(0, run.boost - 1)
        finally:
            run.rollouts.close()
        arr = {key: np.asarray(v) for key, v in run.rec.items()}
        return PlanResult(unit=target.unit, ctrl=arr["ctrl"], qpos=arr["qpos"], qvel=arr["qvel"],
                          sensordata=arr["sens"], link_pos=arr["lp"], link_quat=arr["lq"], base_ctrl=run.base,
                          frames=len(arr["ctrl"]), target_frames=target.frames, retries=run.retries,
                          plan_seconds=time.perf_counter() - t_start, physics_steps=run.rollouts.physics_steps,
                          failed_at=failed_at, reason=reason, history=run.history)

"""Stage ``feasible`` (per reference): physics-based retargeting on the CPU.

Input: one ``annotate`` artifact (a kinematic reference). The method is
`feasible.Planner` (receding-horizon MPPI over residuals on the reference's
inverse-dynamics feed-forward PD targets, squeeze where the hands hold the
object, recovery by backtracking) on the environment's model; the result is
then judged by replaying it in the tracking environment with a zero action
(`feasible.judge`): success is the environment's termination table against the
kinematic reference. Output: a `schemas.plan.Plan` (the reference plus the
executed trajectory); a failed plan keeps its artifact, marked failed.

Which references are planned: ``select`` (globs of annotate unit names). The
smoke profile plans one walk-up azimuth per real clip; the ``cpu`` profile
every reference. Units are independent: ``weave run --runner dask`` spreads
them over workers, ``threads`` per unit.
"""

from __future__ import annotations

import fnmatch
import logging
from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from env.references import ReferenceBank, ReferenceError
from feasible.artifact import to_plan
from feasible.judge import judge
from feasible.planner import NoiseConfig, Planner, PlannerConfig, RecoveryConfig
from feasible.rollouts import planning_model
from feasible.squeeze import SqueezeConfig
from feasible.target import PlanTarget
from pipeline.stage import Inputs, Metrics, StageError, StageParams, UnitPlan
from pipeline.store import ArtifactWriter
from schemas import SchemaError
from schemas.plan import Plan
from schemas.reference import Reference

__all__ = ["HEADLINE", "SCHEMA", "Params", "planner_config", "run", "units"]

log = logging.getLogger(__name__)

SCHEMA = Plan.SCHEMA
HEADLINE = ("success", "progress", "E_obj_p_cm", "plan_s_per_motion_s", "retries")


class Params(StageParams):
    select: list[str] = Field(["*"], description="globs of annotate units (references) to plan")
    samples: int = Field(64, gt=1, description="MPPI samples per iteration")
    iterations: int = Field(2, gt=0, description="MPPI iterations per replanning step")
    knot_steps: int = Field(5, gt=0, description="control steps between spline knots (and between replans)")
    horizon_knots: int = Field(8, gt=1, description="knots in the planning horizon")
    temperature: float = Field(0.5, gt=0)
    elite_frac: float = Field(0.2, gt=0, le=1)
    anneal: float = Field(0.6, gt=0, le=1, description="noise factor per MPPI iteration")
    residual_weight: float = Field(0.5, ge=0, description="cost per rad^2 of knot residuals (summed)")
    noise_legs: float = Field(0.10, ge=0, description="knot residual std, legs (rad)")
    noise_waist: float = Field(0.05, ge=0, description="knot residual std, waist (rad)")
    noise_arms: float = Field(0.05, ge=0, description="knot residual std, arms (rad)")
    squeeze_depth_m: float = Field(SqueezeConfig().depth, ge=0,
                                   description="palm targets inside the surface where contact is expected (m)")
    finger_close: float = Field(SqueezeConfig().finger_close, ge=0,
                                description="extra finger closure where contact is expected (rad)")
    squeeze_direction: Literal["normal", "opposing"] = Field(
        SqueezeConfig().direction, description="palm push along the inward surface normal, or, where both "
        "hands are expected, towards the other palm")
    backtrack_knots: int = Field(5, ge=1)
    max_retries: int = Field(3, ge=0)
    threads: int = Field(2, gt=0, description="rollout threads per unit")
    seed: int = 0
    time_budget_s: float | None = Field(None, gt=0, description="planning time per reference (None: no limit)")
    cost_weights: dict[str, float] = Field({}, description="cost term -> weight, overriding "
                                           "feasible.cost.default_cost's (0 removes the term)")

    @field_validator("cost_weights")
    @classmethod
    def _known_terms(cls, v: dict[str, float]) -> dict[str, float]:
        PlannerConfig(cost_weights=v).cost_terms()  # refuses unknown terms
        return v


def planner_config(p: Params) -> PlannerConfig:
    return PlannerConfig(
        samples=p.samples, iterations=p.iterations, knot_steps=p.knot_steps, horizon_knots=p.horizon_knots,
        temperature=p.temperature, elite_frac=p.elite_frac, anneal=p.anneal, threads=p.threads, seed=p.seed,
        residual_weight=p.residual_weight,
        noise=NoiseConfig(p.noise_legs, p.noise_waist, p.noise_arms),
        recovery=RecoveryConfig(backtrack_knots=p.backtrack_knots, max_retries=p.max_retries),
        squeeze=SqueezeConfig(depth=p.squeeze_depth_m, finger_close=p.finger_close,
                              direction=p.squeeze_direction),
        cost_weights=dict(p.cost_weights))


def units(params: Params, upstream: Mapping[str, Sequence[UnitPlan]]) -> list[UnitPlan]:
    """One unit per selected ``annotate`` reference."""
    return [UnitPlan(name=u.name, clip=u.clip, inputs={"annotate": [u.name]})
            for u in upstream.get("annotate", []) if any(fnmatch.fnmatchcase(u.name, g) for g in params.select)]


def _hand_contact_frac(plan: Plan) -> float:
    """Of the executed frames where the reference expects a hand on the object, the fraction in which
    that hand touches it (both hands counted)."""
    n = plan.executed_frames
    expected = np.asarray(plan.hand_expected_contact[:n], bool)
    found = np.asarray(plan.contact_found, bool)
    per_hand = found.reshape(n, 2, -1).any(axis=-1)
    total = int(expected.sum())
    return float((expected & per_hand).sum() / total) if total else 1.0


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    unit = inputs.unit.name
    try:
        ref = Reference.read(inputs.one("annotate"))
        bank = ReferenceBank.from_references({unit: ref})
    except (SchemaError, ReferenceError) as e:
        raise StageError(f"{unit}: {e}") from e
    cfg = planner_config(params)
    target = PlanTarget.from_bank(bank, 0)
    result = Planner(cfg).plan(target, time_budget_s=params.time_budget_s)
    pm = planning_model(target.object_name)
    plan = to_plan(ref, result, pm, cfg)
    verdict = judge(plan, unit)
    plan = to_plan(ref, result, pm, cfg, verdict)
    plan.write(out)
    motion_s = (result.frames - 1) / target.fps
    log.info("%s: %s after %.1f s of %.1f s (%s), %.1f s of planning per s", unit,
             "success" if verdict.success else "failed", verdict.end_frame / target.fps, target.duration_s,
             verdict.reason, result.plan_seconds / max(motion_s, 1e-9))
    return {
        "success": bool(verdict.success),
        "progress": float(verdict.end_frame / max(target.frames - 1, 1)),
        "failed_at_s": None if verdict.success else float(verdict.end_frame / target.fps),
        "failure": plan.failure,
        "planned_s": float(motion_s),
        "duration_s": float(target.duration_s),
        "plan_seconds": float(result.plan_seconds),
        "plan_s_per_motion_s": float(plan.plan_s_per_motion_s),
        "retries": int(result.retries),
        "hand_contact_frac": _hand_contact_frac(plan),
        **{k: float(v) for k, v in verdict.errors.items()},
        "physics_steps_per_s": float(result.physics_steps / max(result.plan_seconds, 1e-9)),
    }

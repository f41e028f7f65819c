"""Physics-based retargeting quality: the sampling planner on the real references and one per synthetic object.

Plans, with the ``feasible`` stage's code and params (``dag.yaml``'s defaults, or
``--set key=value`` for any of them), the 8 references of the two real clips
(3 train + 5 test walk-ups of ``sub3_largebox_003`` and ``sub10_largebox_049``)
and the first train reference of every synthetic object, then judges each plan
by replaying it in the tracking environment (success = the environment's
termination table against the kinematic reference). Prints one row per
reference (success, progress, where and why it failed, E_* errors, hands in
contact where expected, planning seconds per second of motion, retries) and,
last, one JSON line::

    {"success_real": ..., "success_synthetic": ..., "progress_real": ..., "E_obj_p_cm_real": ...,
     "plan_s_per_motion_s": ...}

(E_obj over the successful real references; planning seconds per second of
motion over every planned reference, on ``threads`` threads.)

    python benchmarks/feasible_quality.py [--real-only] [--units GLOB ...] [--set samples=96]
        [--references approach.carry=walk]
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import logging
from pathlib import Path

import numpy as np
import yaml
from reference_set import annotate_artifacts  # benchmarks/reference_set.py, next to this script
from rich.console import Console
from rich.table import Table

from env.references import ReferenceBank
from feasible.artifact import to_plan
from feasible.judge import judge
from feasible.planner import Planner
from feasible.rollouts import planning_model
from feasible.target import PlanTarget
from policies.precision import cpu_description
from schemas.reference import Reference
from stages import feasible

log = logging.getLogger("feasible_quality")
ROOT = Path(__file__).resolve().parents[1]
REAL = ("sub3_largebox_003__az*", "sub10_largebox_049__az*")


def _params(overrides: list[str]) -> feasible.Params:
    dag = yaml.safe_load((ROOT / "dag.yaml").read_text())
    p = dict(dag["stages"]["feasible"].get("params", {}))
    p.pop("select", None)
    for kv in overrides:
        k, _, v = kv.partition("=")
        p[k] = yaml.safe_load(v)
    return feasible.Params(**p)


def _pick(arts: dict, real_only: bool, globs: list[str] | None) -> list[str]:
    units = sorted(arts)
    if globs:
        return [u for u in units if any(fnmatch.fnmatchcase(u, g) for g in globs)]
    real = [u for u in units if any(fnmatch.fnmatchcase(u, g) for g in REAL)]
    if real_only:
        return real
    first: dict[str, str] = {}
    for u in units:
        a = arts[u].attrs
        if u not in real and a.get("split") == "train":
            first.setdefault(str(a.get("object")), u)
    return real + sorted(first.values())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real-only", action="store_true")
    ap.add_argument("--units", nargs="*", help="annotate unit globs (default: the real ones and one per object)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="feasible param override k=v")
    ap.add_argument("--references", action="append", default=[], metavar="STAGE.PARAM=VALUE",
                    help="plan the references of the DAG with this override (computed beforehand)")
    ap.add_argument("--budget-s", type=float, default=None, help="planning time per reference (s)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "feasible",
                    help="rows.json and, per reference, <unit>.npz with the executed plan and the reference")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    for noisy in ("models", "matplotlib"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    args.out.mkdir(parents=True, exist_ok=True)
    params = _params(args.overrides)
    cfg = feasible.planner_config(params)
    arts = annotate_artifacts(args.references)
    rows = []
    for unit in _pick(arts, args.real_only, args.units):
        ref = Reference.read(arts[unit])
        target = PlanTarget.from_bank(ReferenceBank.from_references({unit: ref}), 0)
        res = Planner(cfg).plan(target, time_budget_s=args.budget_s)
        plan = to_plan(ref, res, planning_model(target.object_name), cfg)
        verdict = judge(plan, unit)
        plan = to_plan(ref, res, planning_model(target.object_name), cfg, verdict)
        motion = (res.frames - 1) / target.fps
        row = {"unit": unit, "object": ref.object, "real": unit.startswith("sub"), "success": verdict.success,
               "progress": verdict.end_frame / max(target.frames - 1, 1),
               "failed_at_s": None if verdict.success else verdict.end_frame / target.fps,
               "failure": plan.failure, "duration_s": target.duration_s,
               "hand_contact_frac": feasible._hand_contact_frac(plan),
               "plan_s_per_motion_s": res.plan_seconds / max(motion, 1e-9), "plan_seconds": res.plan_seconds,
               "retries": res.retries, **verdict.errors}
        rows.append(row)
        log.info("%s", json.dumps(row))
        # the executed plan beside the reference, to inspect where it failed (numpy arrays, no pickles)
        np.savez_compressed(args.out / f"{unit}.npz", ref_qpos=ref.qpos, ref_object_pose=ref.object_pose,
                            ref_phase=np.asarray(ref.phase), exec_qpos=plan.exec_qpos,
                            exec_object_pose=plan.exec_object_pose, contact_force=plan.contact_force,
                            ctrl=plan.ctrl, fps=target.fps)
        (args.out / "rows.json").write_text(json.dumps(rows, indent=1))
    t = Table(title=f"Sampling planner ({params.samples} samples x {params.iterations} iterations, "
                    f"{params.horizon_knots * params.knot_steps / 50:.1f} s horizon, {params.threads} threads)")
    for c in ("reference", "object", "success", "progress", "failed at / why", "E_anchor cm", "E_obj cm",
              "hands in contact", "plan s/s", "retries"):
        t.add_column(c, justify="left" if c in ("reference", "object", "failed at / why") else "right")
    for r in rows:
        why = "" if r["success"] else f"{r['failed_at_s']:.1f} s {r['failure']}"
        t.add_row(r["unit"], r["object"], "yes" if r["success"] else "no", f"{r['progress']:.2f}", why,
                  f"{r.get('E_anchor_p_cm', float('nan')):.1f}", f"{r.get('E_obj_p_cm', float('nan')):.1f}",
                  f"{r['hand_contact_frac']:.2f}", f"{r['plan_s_per_motion_s']:.1f}", str(r["retries"]))
    Console().print(t)
    cpu = cpu_description()
    Console().print(f"CPU {cpu['model']}")
    real = [r for r in rows if r["real"]]
    synth = [r for r in rows if not r["real"]]
    ok_real = [r for r in real if r["success"]]
    print(json.dumps({
        "success_real": round(float(np.mean([r["success"] for r in real])), 3) if real else None,
        "success_synthetic": round(float(np.mean([r["success"] for r in synth])), 3) if synth else None,
        "progress_real": round(float(np.mean([r["progress"] for r in real])), 3) if real else None,
        "E_obj_p_cm_real": round(float(np.mean([r["E_obj_p_cm"] for r in ok_real])), 2) if ok_real else None,
        "plan_s_per_motion_s": round(float(np.mean([r["plan_s_per_motion_s"] for r in rows])), 1) if rows else None,
    }))


if __name__ == "__main__":
    main()

"""Grasp refinement quality on the bundled OMOMO clips (or every default clip), next to their targets.

    python benchmarks/refine_quality.py [--clips sub3_largebox_003 sub10_largebox_049]
                                        [--render docs/img/refine_grasp.png]
    python benchmarks/refine_quality.py --all

Runs ``load``, ``retarget`` and ``refine_hands`` (no Prefect, a temporary
artifact store) on both bundled clips, prints a table of the stage metrics with
the targets, and as its LAST line one JSON object ``{unit: {metric: value}}``.

``--all``: every clip of the project's ``dag.yaml`` (its ``load``, ``retarget`` and
``refine_hands`` params, as ``make run`` uses them: 2 real, 18 synthetic), a
row per clip (the refine metrics and retarget's ``penetration_frac``) and a
per-object summary (worst clip per object). An object *holds* when every one of
its clips has ``hold_rate`` >= 0.8. Last line:
``{"objects_holding", "objects", "min_hold_rate", "min_qfc_positive_frac",
"max_retarget_penetration_frac", "clips": {clip: {...}}, "per_object": {object: {...}}}``.
``fps`` is solved frames per second of CPU time of the solving thread (one core).
``--render`` also writes the README close-up: one contact frame of the first
clip, the refined grasp (left) next to the IK-only grasp (right), offscreen
via OSMesa.
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
from pathlib import Path

import numpy as np

from viz.render import configure_gl

configure_gl("osmesa")  # before mujoco is imported; only used by --render

from grasp.metrics import METRIC_KEYS  # noqa: E402
from pipeline.local import run_unit  # noqa: E402
from pipeline.plan import build_plan, default_dag_path  # noqa: E402
from pipeline.stage import UnitPlan  # noqa: E402
from pipeline.store import ArtifactStore  # noqa: E402
from schemas.refine_hands import RefinedHands  # noqa: E402
from schemas.retarget import Retargeted  # noqa: E402
from stages import load, refine_hands, retarget  # noqa: E402

log = logging.getLogger("refine_quality")

CLIPS = ("sub3_largebox_003", "sub10_largebox_049")
#: metric -> (comparison, target); None: reported, no target.
TARGETS: dict[str, tuple[str, float] | None] = {
    "qfc_positive_frac": (">=", 0.9),
    "tip_dist_mean_mm": ("<=", 5.0),
    "penetration_max_mm": ("<=", 2.0),
    "wrist_shift_mean_cm": None,
    "fps": (">=", 10.0),
    "hold_rate": (">=", 0.8),
    "hold_rate_ik": None,
    "contact_frames": None,
    "pass_frames": None,
    "failed_frames": None,
}


def _run(store: ArtifactStore, stage, unit: str, inputs: dict, params):
    """The artifact of the per-clip unit ``unit`` of ``stage`` on ``inputs`` ({stage: artifact})."""
    u = UnitPlan(name=unit, clip=unit, inputs={k: [unit] for k in inputs})
    key = stage.__name__.rsplit(".", 1)[-1][0] * 64
    return run_unit(stage, params, u, {k: {unit: a} for k, a in inputs.items()}, store, key)


def render(refined, retargeted, out: Path) -> Path:
    """Close-up of the most closed grasp (highest Q-hat) of a clip: refined | IK-only."""
    import mujoco

    from grasp.refine import arm_hand_x, full_robot_qpos
    from models.scene import build
    from viz.render import CameraConfig, Renderer, save_png

    fine, ik = RefinedHands.read(refined), Retargeted.read(retargeted, only=Retargeted.TRAJECTORY)
    q_ref, q_ik_body = np.asarray(fine.robot_qpos), np.asarray(ik.qpos, dtype=np.float64)
    q_ik = full_robot_qpos(q_ik_body, arm_hand_x(q_ik_body, np.asarray(ik.finger_qpos, dtype=np.float64)))
    t = int(np.argmax(np.where(fine.qhat_valid, fine.qhat, -np.inf)))
    pose = np.asarray(ik.object_pose, dtype=np.float64)[t]
    sc = build(object=fine.object, table=False)
    d = mujoco.MjData(sc.model)
    images = []
    palm = sc.model.site("left_hand_palm_center").id
    with Renderer(sc.model, width=480, height=480) as r:
        for q in (q_ref[t], q_ik[t]):
            d.qpos[: len(q)] = q
            d.qpos[sc.object_qpos_adr : sc.object_qpos_adr + 7] = pose
            mujoco.mj_forward(sc.model, d)
            look = tuple(float(v) for v in d.site_xpos[palm])
            images.append(r.render(d, CameraConfig(lookat=look, distance=0.55, azimuth=200.0, elevation=-25.0)))
    log.info("rendered frame %d", t)
    return save_png(np.concatenate(images, axis=1), out)


HOLDS = 0.8  # hold_rate of every clip of an object for the object to count as held


def measure(clips: tuple[str, ...] | None, render_to: Path | None = None) -> dict[str, dict]:
    """Refine metrics per clip, plus ``object`` and retarget's ``retarget_penetration_frac``; ``clips``
    None: every clip of ``dag.yaml`` with its params, else these clips with the stages' default params."""
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        store = ArtifactStore(tmp)
        if clips is None:
            dag = build_plan(default_dag_path())
            lp, rp, fp = (dag.stage(n).params for n in ("load", "retarget", "refine_hands"))
        else:
            lp, rp, fp = load.Params(), retarget.Params(), refine_hands.Params()
        plans = {u.name: u for u in load.units(lp, {})}
        clips = tuple(plans) if clips is None else clips
        for i, clip in enumerate(clips):
            log.info("%d/%d %s", i + 1, len(clips), clip)
            la = run_unit(load, lp, plans[clip], {}, store, "l" * 64)
            ra = _run(store, retarget, clip, {"load": la}, rp)
            fa = _run(store, refine_hands, clip, {"retarget": ra, "load": la}, fp)
            results[clip] = {k: fa.metrics[k] for k in METRIC_KEYS}  # the stage's order (the manifest sorts)
            results[clip]["object"] = str(RefinedHands.read(fa, only=()).object)
            results[clip]["retarget_penetration_frac"] = float(ra.metrics["penetration_frac"])
            if render_to is not None and clip == clips[0]:
                render(fa, ra, render_to)
    return results


def _ok(v, t) -> str:
    if t is None or v is None:
        return ""
    op, x = t
    return "ok" if (v >= x if op == ">=" else v <= x) else "MISS"


def summary(res: dict[str, dict]) -> dict:
    """The ``--all`` figures: per object the worst clip's hold, Q_FC and retarget penetration; the totals."""
    per: dict[str, dict] = {}
    for r in res.values():
        o = per.setdefault(r["object"], {"clips": 0, "min_hold_rate": 1.0, "min_qfc_positive_frac": 1.0,
                                         "max_retarget_penetration_frac": 0.0, "max_tip_dist_mean_mm": 0.0})
        o["clips"] += 1
        o["min_hold_rate"] = min(o["min_hold_rate"], float(r["hold_rate"]))
        o["min_qfc_positive_frac"] = min(o["min_qfc_positive_frac"], float(r["qfc_positive_frac"]))
        o["max_retarget_penetration_frac"] = max(o["max_retarget_penetration_frac"],
                                                 float(r["retarget_penetration_frac"]))
        o["max_tip_dist_mean_mm"] = max(o["max_tip_dist_mean_mm"], float(r["tip_dist_mean_mm"]))
    for o in per.values():
        o["holds"] = o["min_hold_rate"] >= HOLDS
    return {"objects_holding": sum(o["holds"] for o in per.values()), "objects": len(per),
            "min_hold_rate": min(o["min_hold_rate"] for o in per.values()),
            "min_qfc_positive_frac": min(o["min_qfc_positive_frac"] for o in per.values()),
            "max_retarget_penetration_frac": max(o["max_retarget_penetration_frac"] for o in per.values()),
            "clips": res, "per_object": per}


def print_all(res: dict[str, dict]) -> dict:
    """The per-clip and per-object tables of ``--all``; returns `summary`."""
    cols = ("qfc_positive_frac", "hold_rate", "hold_rate_ik", "tip_dist_mean_mm", "penetration_max_mm",
            "retarget_penetration_frac", "fps")
    short = ("qfc>0", "hold", "hold_ik", "tip mm", "pen mm", "ret. pen", "fps")
    print(f"{'clip':<26}{'object':<14}" + "".join(f"{c:>10}" for c in short))
    for clip, r in res.items():
        print(f"{clip:<26}{r['object']:<14}" + "".join(f"{float(r[c]):>10.3f}" for c in cols))
    out = summary(res)
    print()
    print(f"{'object':<14}{'clips':>6}{'min hold':>10}{'min qfc>0':>11}{'max ret. pen':>14}{'holds':>7}")
    for name, o in sorted(out["per_object"].items()):
        print(f"{name:<14}{o['clips']:>6}{o['min_hold_rate']:>10.2f}{o['min_qfc_positive_frac']:>11.2f}"
              f"{o['max_retarget_penetration_frac']:>14.3f}{'yes' if o['holds'] else 'no':>7}")
    print(f"\nobjects holding (every clip hold_rate >= {HOLDS}): {out['objects_holding']} of {out['objects']} "
          "(target 9); min hold_rate target >= 0.8, min qfc_positive_frac >= 0.9, "
          "max retarget penetration_frac <= 0.05")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", nargs="+", default=list(CLIPS))
    ap.add_argument("--render", type=Path, default=None, help="write the refined-vs-IK close-up PNG here")
    ap.add_argument("--all", action="store_true", help="every default clip, with the per-object summary")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO if args.all else logging.WARNING, format="%(message)s")
    if args.all:
        logging.getLogger().setLevel(logging.WARNING)
        log.setLevel(logging.INFO)
        print(json.dumps(print_all(measure(None, args.render))))
        return
    res = measure(tuple(args.clips), args.render)
    head = f"{'metric':<22}{'target':>10}" + "".join(f"{c:>24}" for c in res)
    print(head)
    print("-" * len(head))
    for k, t in TARGETS.items():
        tgt = "" if t is None else f"{t[0]} {t[1]:g}"
        cells = ""
        for c in res:
            v = res[c].get(k)
            s = "n/a" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))
            cells += f"{s + ' ' + _ok(v, t):>24}"
        print(f"{k:<22}{tgt:>10}{cells}")
    print(json.dumps(res))


if __name__ == "__main__":
    main()

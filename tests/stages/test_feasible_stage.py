"""Stage ``feasible`` on a constructed standing reference: units by ``select``, the Plan artifact, metrics,
and ``train.references=feasible`` on its output."""

from __future__ import annotations

import numpy as np
import pytest
from standing_store import TINY, annotate_artifact

from pipeline.local import run_unit
from pipeline.stage import UnitPlan
from pipeline.store import ArtifactStore
from schemas.plan import Plan
from schemas.reference import Reference
from stages import feasible, train

TINY_PLAN = dict(samples=4, iterations=1, horizon_knots=2, threads=1)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    store = ArtifactStore(str(tmp_path_factory.mktemp("store")))
    ref = annotate_artifact(store, "s_train", "smallbox", "train", 0.4)
    p = feasible.Params(**TINY_PLAN)
    art = run_unit(feasible, p, UnitPlan("s_train", "s_train", inputs={"annotate": ["s_train"]}),
                   {"annotate": {"s_train": ref}}, store, "f" * 64)
    return store, ref, art, art.manifest["metrics"]


def test_units_follow_select():
    up = {"annotate": [UnitPlan(n, n) for n in ("sub3_x__az0", "sub3_x__az1", "synth_a__az0")]}
    names = lambda sel: [u.name for u in feasible.units(feasible.Params(select=sel), up)]
    assert names(["*"]) == ["sub3_x__az0", "sub3_x__az1", "synth_a__az0"]
    assert names(["*__az0"]) == ["sub3_x__az0", "synth_a__az0"]
    assert names([]) == []
    assert feasible.units(feasible.Params(select=["sub3_x__az1"]), up)[0].inputs == {"annotate": ["sub3_x__az1"]}


def test_plan_artifact_and_metrics(planned):
    _, ref, art, m = planned
    plan = Plan.read(art)
    frames = len(np.asarray(plan.qpos))
    assert plan.success and plan.executed_frames == frames and plan.failed_frame is None
    assert plan.exec_qpos.shape == (frames, 36) and plan.ctrl.shape == (frames, 41)
    assert m["success"] is True and m["progress"] == pytest.approx(1.0) and m["retries"] == 0
    assert m["hand_contact_frac"] == 1.0  # a standing reference expects no contact
    assert m["plan_s_per_motion_s"] > 0 and m["E_anchor_p_cm"] < 2.0
    # the kinematic reference travels unchanged inside the plan
    np.testing.assert_array_equal(plan.qpos, Reference.read(ref).qpos)


def test_train_on_feasible_references(planned):
    store, ref, art, _ = planned
    pol = run_unit(train, train.Params(**{**TINY, "references": "feasible"}), UnitPlan("all", "all"),
                    {"annotate": {"s_train": ref}, "feasible": {"s_train": art}}, store, "g" * 64)
    m = pol.manifest["metrics"]
    assert m["iterations"] == TINY["iterations"] and m["references"] == "feasible"
    assert m["train_references"] == 1 and m["failed_plans_left_out"] == 0


def test_the_stage_defaults_are_the_planner_library_defaults():
    """One definition: the stage's params by default give the library's PlannerConfig (the squeeze depth was
    once 2 cm in the stage and 5 cm in the library, and the stage ran with 2 cm)."""
    from feasible.planner import PlannerConfig

    cfg = feasible.planner_config(feasible.Params())
    ref = PlannerConfig()
    assert cfg.squeeze == ref.squeeze and cfg.noise == ref.noise and cfg.recovery == ref.recovery
    assert (cfg.samples, cfg.iterations, cfg.knot_steps, cfg.horizon_knots, cfg.temperature, cfg.elite_frac,
            cfg.anneal, cfg.residual_weight) == (ref.samples, ref.iterations, ref.knot_steps, ref.horizon_knots,
                                                 ref.temperature, ref.elite_frac, ref.anneal, ref.residual_weight)


def test_cost_weights_reach_the_planner_and_unknown_terms_are_refused():
    from feasible.planner import Planner

    terms = Planner(feasible.planner_config(feasible.Params(cost_weights={"planted_feet": 0.0, "grip": 5.0}))).terms
    assert terms["planted_feet"].weight == 0.0 and terms["grip"].weight == 5.0
    assert Planner(feasible.planner_config(feasible.Params())).terms["planted_feet"].weight == 30.0
    with pytest.raises(ValueError, match="unknown cost terms \\['feet'\\]"):
        feasible.Params(cost_weights={"feet": 1.0})

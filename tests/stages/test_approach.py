"""The `approach` stage: unit planning, one walk-up end to end, rejection, unavailable backend."""

from __future__ import annotations

import numpy as np
import pytest

from fixtures.stages import run_stage
from fixtures.walkup import standing_interaction
from models.robot import names
from pipeline.stage import StageError, UnitPlan
from pipeline.store import ArtifactStore
from schemas import MemorySource
from schemas.refine_hands import RefinedHands
from stages import approach
from walk import GATE_KEYS

CLIP = "sub99_largebox_001"


def fake_source(inter) -> MemorySource:
    """What approach reads from a refine_hands artifact: the trajectory arrays and the attrs."""
    arrays = {"qpos": inter.qpos, "finger_qpos": inter.finger_qpos, "object_pose": inter.object_pose}
    attrs = {"schema": RefinedHands.SCHEMA, "fps": inter.fps, "object": inter.object_name, "clip": CLIP}
    return MemorySource(arrays, attrs, "refine_hands")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return ArtifactStore(str(tmp_path_factory.mktemp("approach") / "arts"))


@pytest.fixture(scope="module")
def source():
    return fake_source(standing_interaction(n=20, reach_rad=0.2))


def run_azimuth(store, source, k=0, k_total=3, params=None, key="a" * 64):
    params = params or approach.Params()
    u = UnitPlan(name=f"{CLIP}__az{k}", clip=CLIP, inputs={params.source_stage: [CLIP]},
                 key_extra={"azimuth_index": k, "azimuths": k_total})
    return run_stage(approach, store, u, key, {params.source_stage: {CLIP: source}}, params)


def test_units_fan_out_per_clip_and_azimuth_with_the_split():
    p = approach.Params()
    ups = [UnitPlan(name=c, clip=c) for c in ("sub3_largebox_003", "sub10_largebox_049")]
    plans = approach.units(p, {"refine_hands": ups})
    assert [u.name for u in plans] == [f"sub3_largebox_003__az{k}" for k in range(3)] + \
        [f"sub10_largebox_049__az{k}" for k in range(5)]
    assert all(u.inputs == {"refine_hands": [u.clip]} for u in plans)
    assert [u.key_extra["azimuth_index"] for u in plans] == [0, 1, 2, 0, 1, 2, 3, 4]
    assert {u.meta["split"] for u in plans[:3]} == {"train"} and {u.meta["split"] for u in plans[3:]} == {"test"}
    # one line switches the source stage
    alt = approach.units(approach.Params(source_stage="retarget"), {"retarget": ups[:1]})
    assert alt[0].inputs == {"retarget": ["sub3_largebox_003"]}
    with pytest.raises(StageError, match="not an input"):
        approach.units(p, {"retarget": ups})


def test_walk_up_end_to_end(store, source):
    art, m = run_azimuth(store, source, k=1)
    assert list(m)[: len(GATE_KEYS)] == list(GATE_KEYS)
    assert m["passed"] is True and m["retries"] >= 0
    assert {"path_length_m", "duration_s", "mean_speed_m_s", "generation_s"} <= set(m)
    assert 2.0 <= m["path_length_m"] and m["mean_speed_m_s"] > 0.1
    a = art.attrs
    p = a["seam_index"]
    q = art["qpos"]
    seam = a["seam_source_index"]
    src = source["qpos"]
    np.testing.assert_allclose(q[p:], src[seam:])  # interaction kept exactly from the seam on
    assert q.shape == (p + len(src) - seam, 36) and art["finger_qpos"].shape == (len(q), 24)
    assert np.all(art["object_pose"][:p] == art["object_pose"][p])  # object static at its seam pose
    assert art["phase"][:p].max() == 0 and art["phase"][p:].min() == 1
    assert a["backend"] == "lipm" and a["backend_version"] and a["split"] == "train"
    assert a["joint_names"] == list(names.BODY_JOINTS)
    start = np.asarray(a["start_xy"])
    assert 2.0 <= np.linalg.norm(start - np.asarray(a["target_xy"])) <= 4.0
    np.testing.assert_allclose(q[0, :2], start, atol=0.15)  # the walk starts at the start
    # the gates' figures
    assert m["terminal_joint_err_deg"] <= 1 and m["terminal_root_err_cm"] <= 1 and m["zmp_inside_frac"] == 1.0
    assert m["joint_limit_violations"] == 0 and m["object_clearance_min_m"] >= 0.1


def test_a_prefix_failing_every_try_is_rejected(store, source, monkeypatch, caplog):
    calls = []
    monkeypatch.setattr(approach, "failed_gates", lambda m, cfg=None: calls.append(1) or ["zmp_inside_frac"])
    params = approach.Params(max_retries=2)
    with pytest.raises(StageError, match=r"rejected after 3 tries.*try 0: zmp_inside_frac=.*try 2: zmp_inside_frac"):
        run_azimuth(store, source, k=2, params=params, key="b" * 64)
    assert len(calls) == 3
    assert store.keys("approach", f"{CLIP}__az2") == []  # nothing stored
    assert any(r.levelname == "ERROR" and "rejected" in r.message for r in caplog.records)


def test_unavailable_backend_fails_clearly(store, source):
    with pytest.raises(StageError, match="unknown approach backend 'nope'"):
        run_azimuth(store, source, params=approach.Params(backend="nope"), key="c" * 64)


def test_carry_walk_remakes_the_carry_and_marks_its_rows(store):
    from fixtures.walkup import carrying_interaction

    inter, _, _ = carrying_interaction()
    art, m = run_azimuth(store, fake_source(inter), k=0, k_total=1, params=approach.Params(carry="walk"),
                         key="c" * 64)
    a = art.attrs
    p, ci = a["seam_index"], a["carry_info"]
    start, end = ci["rows"]
    phase = np.asarray(art["phase"])
    assert a["carry"] == "walk" and m["carry_walk"] is True
    np.testing.assert_array_equal(np.flatnonzero(phase == 2), np.arange(p + start, p + end))
    assert phase[:p].max() == 0 and set(phase[p:].tolist()) == {1, 2}
    assert m["carry_zmp_inside_frac"] == pytest.approx(ci["zmp_inside_frac"]) and m["carry_duration_s"] > 1.0
    # the captured frames before and after the walk are kept exactly
    q, src = art["qpos"], inter.qpos[a["seam_source_index"]:]
    np.testing.assert_allclose(q[p:p + start], src[:start])
    np.testing.assert_allclose(q[p + end:], src[ci["captured_frames"][1]:])
    # by default the interaction stays as captured
    art2, m2 = run_azimuth(store, fake_source(inter), k=0, k_total=1, key="d" * 64)
    assert art2.attrs["carry"] == "captured" and m2["carry_walk"] is False
    assert np.all(np.asarray(art2["phase"])[art2.attrs["seam_index"]:] == 1)


def test_the_carry_posture_param_reaches_the_walk(store):
    """`carry_posture` chooses the walk's upper body; the artifact's `carry_info` says which it got."""
    from fixtures.walkup import holding_interaction

    inter, _, _ = holding_interaction()
    got = {}
    for posture, key in (("upright", "f" * 64), ("held", "0" * 64)):
        art, _ = run_azimuth(store, fake_source(inter), k=0, k_total=1, key=key,
                             params=approach.Params(carry="walk", carry_posture=posture))
        got[posture] = art.attrs["carry_info"]
    assert got["upright"]["posture"] == "upright" and got["held"]["posture"] == "held"
    assert 0.0 < got["upright"]["ik_hand_err_max_cm"] < 3.0 and got["held"]["ik_hand_err_max_cm"] == 0.0
    with pytest.raises(ValueError):
        approach.Params(carry="walk", carry_posture="slouched")


def test_a_carry_walk_that_cannot_be_made_keeps_the_captured_carry(store, monkeypatch, caplog):
    from fixtures.walkup import carrying_interaction

    def fail(*args, **kwargs):
        raise RuntimeError("the pattern generator found no solution\ndetails")

    monkeypatch.setattr(approach, "remake_carry", fail)
    inter, _, _ = carrying_interaction()
    art, m = run_azimuth(store, fake_source(inter), k=0, k_total=1, params=approach.Params(carry="walk"),
                         key="e" * 64)
    assert art.attrs["carry"] == "captured" and m["carry_walk"] is False
    assert art.attrs["carry_info"]["reason"] == "walk generation failed: RuntimeError"
    assert np.all(np.asarray(art["phase"])[art.attrs["seam_index"]:] == 1)
    assert any("carry walk could not be made" in r.getMessage() and "no solution" in r.getMessage()
               and "\n" not in r.getMessage() for r in caplog.records)

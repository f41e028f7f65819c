"""Synthetic human–object clips (motion.synth): skeleton, quality checks, determinism, schema.

The quality checks are recomputed here from the clip's own arrays (float32, as a
downstream stage sees them), not taken from the generator's metrics; each check
also has a negative test showing it catches the defect it is meant to catch.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from models import objects
from models.geometry.sdf import ObjectSDF
from motion import synth
from motion.anthropometric import anthropometry, build_skeleton
from motion.skeleton import smplh_skeleton
from motion.synth.metrics import LIMITS, QualityInputs, quality_metrics
from motion.synth.model import build_model
from motion.synth.rules import motion_rules
from motion.synth.skin import build_skin
from schemas.clip import Clip
from spatial.transforms import quat_to_mat

OBJECTS = sorted(motion_rules().objects)


@pytest.fixture(scope="module")
def clips() -> dict[str, synth.SynthClip]:
    """One clip per library object (seed 0): ~1-2 s each."""
    return {name: synth.generate(name, 0) for name in OBJECTS}


def _world(clip: synth.SynthClip):
    sk = build_skeleton(clip.meta["height_m"])
    J = clip.joints.astype(np.float64)
    R = quat_to_mat(clip.body_quat.astype(np.float64))
    op = clip.object_pose.astype(np.float64)
    return sk, J, R, quat_to_mat(op[:, 3:]), op[:, :3]


def _sdf(name: str, pts: np.ndarray, Ro: np.ndarray, po: np.ndarray) -> np.ndarray:
    """Object signed distance of world points (T, K, 3) with the object posed (T, 3, 3), (T, 3)."""
    local = np.einsum("tji,tkj->tki", Ro, pts - po[:, None])
    return ObjectSDF(objects.get(name)).query(local.reshape(-1, 3))[0].reshape(pts.shape[:2])


def _palms(sk, J, R, palm: str) -> np.ndarray:
    """(T, 2, 3) palm contact sites (L, R) from the wrist poses."""
    out = []
    for s in "LR":
        w = sk.index(f"{s}_Wrist")
        local = sk.hands[s].palm_center if palm == "center" else sk.hands[s].palm_distal
        out.append(J[:, w] + R[:, w] @ local)
    return np.stack(out, axis=1)


# ----------------------------------------------------------------------------- skeleton
def test_skeleton_matches_drillis_contini_proportions():
    H = 1.75
    sk = build_skeleton(H)
    lm = anthropometry()["landmarks"]
    p = sk.rest_positions()
    i = sk.index
    assert p[i("L_Ankle"), 2] == pytest.approx(lm["ankle"] * H, abs=1e-9)
    assert p[i("L_Knee"), 2] == pytest.approx(lm["knee"] * H, abs=1e-9)
    assert p[i("L_Hip"), 2] == pytest.approx(lm["hip"] * H, abs=1e-9)
    assert p[i("L_Shoulder"), 2] == pytest.approx(lm["shoulder"] * H, abs=1e-9)
    assert np.linalg.norm(sk.offsets[i("L_Elbow")]) == pytest.approx(lm["upper_arm"] * H)
    assert np.linalg.norm(sk.offsets[i("L_Wrist")]) == pytest.approx(lm["forearm"] * H)
    # wrist to middle fingertip = hand length
    tip_j, tip = sk.hands["L"].tips["Middle"]
    tip_y = p[tip_j, 1] + tip[1] - p[i("L_Wrist"), 1]
    assert tip_y == pytest.approx(lm["hand"] * H, rel=0.01)
    # names/parents are the artifact's, and the right side mirrors the left
    ref = smplh_skeleton()
    assert sk.names == ref.names and sk.parents == ref.parents
    for j, n in enumerate(sk.names):
        if n.startswith("L_"):
            r = sk.index("R_" + n[2:])
            np.testing.assert_allclose(sk.offsets[r], sk.offsets[j] * [1, -1, 1])
            assert [h.range for h in sk.hinges[r]] == [h.range for h in sk.hinges[j]]
    # it scales with the stature
    np.testing.assert_allclose(build_skeleton(1.6).offsets * (1.8 / 1.6), build_skeleton(1.8).offsets, atol=1e-12)


def test_mjspec_model_forward_kinematics_is_the_skeleton():
    import mujoco

    sk = build_skeleton(1.7)
    hm = build_model(sk)
    d = mujoco.MjData(hm.model)
    d.qpos[:] = hm.rest_qpos()
    mujoco.mj_kinematics(hm.model, d)
    np.testing.assert_allclose(d.xpos[hm.body_ids], sk.rest_positions(), atol=1e-12)
    # every non-root joint has limited hinges with human ranges (knees bend one way only)
    assert all(len(h) > 0 for h in sk.hinges[1:])
    knee = next(h for h in sk.hinges[sk.index("L_Knee")] if h.name.endswith(":y"))
    assert knee.range[0] == 0.0 and np.degrees(knee.range[1]) == pytest.approx(140)
    assert hm.model.njnt == 1 + sum(len(h) for h in sk.hinges)


# ----------------------------------------------------------------------------- quality checks
@pytest.mark.parametrize("name", OBJECTS)
def test_hands_on_the_surface_in_contact_frames(clips, name):
    c = clips[name]
    sk, J, R, Ro, po = _world(c)
    palms = _palms(sk, J, R, motion_rules().for_object(name).palm)
    gap = _sdf(name, palms, Ro, po) - np.array([sk.hands[s].palm_half_thickness for s in "LR"])
    held = c.object_contact.astype(bool)
    assert held.any()
    assert np.abs(gap[held]).max() <= LIMITS["hand_gap_max_m"]  # 1 cm: on the surface, not in, not floating
    assert c.metrics["hand_gap_max_m"] <= LIMITS["hand_gap_max_m"]
    # the contact labels mark exactly the held frames on both hands' 16 joints
    for s in "LR":
        assert (c.contact[held][:, sk.hand_joints(s)] == 1).all()
    assert not (c.contact[~held] == 1).any()


@pytest.mark.parametrize("name", OBJECTS)
def test_no_penetration(clips, name):
    c = clips[name]
    sk, J, R, Ro, po = _world(c)
    skin = build_skin(sk)
    depth = skin.radius[None] - _sdf(name, skin.world(J, R), Ro, po)
    assert depth.max() <= LIMITS["penetration_max_m"] + 1e-4  # float32 round-off of the clip
    obj = objects.get(name)
    floor = [obj.lowest_z(q) + p[2] for q, p in zip(c.object_pose[:, 3:].astype(np.float64), po)]
    assert min(floor) >= -LIMITS["floor_penetration_m"]
    assert abs(floor[0]) < 2e-3 and abs(floor[-1]) < 2e-3  # standing on the floor before and after


@pytest.mark.parametrize("name", OBJECTS)
def test_no_foot_skating_in_stance(clips, name):
    c = clips[name]
    sk, J, *_ = _world(c)
    rest_z = sk.rest_positions()[sk.index("L_Ankle"), 2]
    worst = 0.0
    for s in "LR":
        a, t = J[:, sk.index(f"{s}_Ankle")], J[:, sk.index(f"{s}_Toe")]
        flat = a[:, 2] < rest_z + 1e-4  # foot flat on the floor (a swing lifts it at once)
        both = flat[1:] & flat[:-1]
        for p in (a, t):
            v = np.linalg.norm(np.diff(p, axis=0), axis=1) * c.fps
            worst = max(worst, float(v[both].max()))
        assert both.mean() > 0.4  # mostly standing, and it walks: the foot leaves the floor
        assert (~flat).sum() > 10
    assert worst <= LIMITS["foot_skate_max_m_s"] + 1e-4  # float32 positions ~1e-7 m
    assert c.metrics["foot_skate_max_m_s"] <= LIMITS["foot_skate_max_m_s"]


@pytest.mark.parametrize("name", OBJECTS)
def test_bone_lengths_constant(clips, name):
    c = clips[name]
    sk = build_skeleton(c.meta["height_m"])
    J = c.joints.astype(np.float64)
    par = np.array(sk.parents[1:])
    L = np.linalg.norm(J[:, 1:] - J[:, par], axis=-1)
    assert np.abs(L - sk.bone_lengths()[None]).max() <= LIMITS["bone_length_dev_m"]
    assert (L.max(axis=0) - L.min(axis=0)).max() <= 2 * LIMITS["bone_length_dev_m"]


@pytest.mark.parametrize("name", OBJECTS)
def test_object_rides_with_the_hands(clips, name):
    c = clips[name]
    sk, J, R, Ro, po = _world(c)
    palms = _palms(sk, J, R, motion_rules().for_object(name).palm)
    held = np.flatnonzero(c.object_contact)
    for i, s in enumerate("LR"):
        rel = np.einsum("tji,tj->ti", Ro[held], palms[held, i] - po[held])
        assert np.linalg.norm(rel - rel[0], axis=1).max() <= LIMITS["grasp_slip_max_m"]
        w = sk.index(f"{s}_Wrist")
        rel_R = np.einsum("tji,tjk->tik", Ro[held], R[held, w])
        cos = (np.einsum("tij,ij->t", rel_R, rel_R[0]) - 1) / 2
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() <= LIMITS["grasp_slip_max_deg"]
    # and it really is carried: lifted, moved 1-3 m, put down again
    assert po[held, 2].max() - po[0, 2] > 0.04
    assert 0.9 <= np.linalg.norm(po[-1, :2] - po[0, :2]) <= 3.1
    assert c.metrics["quality_ok"], c.metrics["checks"]


def test_checks_catch_defects(clips):
    """Each check flags the defect it exists for (fed a corrupted copy of a good clip's inputs)."""
    c = clips["smallbox"]
    sk = build_skeleton(c.meta["height_m"])
    T = c.n_frames
    good = QualityInputs(
        fps=c.fps, joints32=c.joints, rest_bones=sk.bone_lengths(), parents=sk.parents,
        palm_gap=np.zeros((T, 2)), contact=np.stack([c.object_contact.astype(bool)] * 2, 1),
        skin_depth=np.zeros(T), floor_depth=np.zeros(T),
        feet=np.zeros((T, 2, 2, 3)), stance=np.ones((T, 2), bool), slip_pos=np.zeros((T, 2)), slip_rot=np.zeros((T, 2)))
    assert quality_metrics(good)["quality_ok"]

    def fails(check: str, **bad) -> bool:
        m = quality_metrics(QualityInputs(**{**good.__dict__, **bad}))
        return not m["checks"][check] and not m["quality_ok"]

    floating = np.zeros((T, 2))
    floating[c.object_contact.astype(bool), 0] = 0.02
    assert fails("hand_gap_max_m", palm_gap=floating)
    assert fails("penetration_max_m", skin_depth=np.full(T, 0.008))
    assert fails("floor_penetration_m", floor_depth=np.full(T, 0.01))
    sliding = np.zeros((T, 2, 2, 3))
    sliding[:, 0, :, 0] = np.arange(T)[:, None] * 0.001  # 3 cm/s while "in stance"
    assert fails("foot_skate_max_m_s", feet=sliding)
    stretched = c.joints.copy()
    stretched[100:, sk.index("L_Wrist")] += np.float32(1e-4)
    assert fails("bone_length_dev_m", joints32=stretched)
    assert fails("grasp_slip_max_m", slip_pos=np.full((T, 2), 0.004))
    assert fails("grasp_slip_max_deg", slip_rot=np.full((T, 2), np.radians(3.0)))


# ----------------------------------------------------------------------------- determinism, variation
def test_same_seed_is_bit_identical(clips):
    again = synth.generate("smallbox", 0)
    for name, a in clips["smallbox"].arrays().items():
        b = again.arrays()[name]
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert again.meta == clips["smallbox"].meta


def test_seeds_vary_the_motion(clips):
    a, b = clips["trashcan"], synth.generate("trashcan", 1)
    ka, kb = a.meta["knobs"], b.meta["knobs"]
    # (the carry distance is not among them: at the careful carry pace, timing.max_duration shortens
    # every default clip's carry to timing.min_carry)
    for k in ("facing_yaw_deg", "carry_turn_deg", "lift_m"):
        assert ka[k] != kb[k], k
    assert a.meta["timings"] != b.meta["timings"] and a.meta["height_m"] != b.meta["height_m"]
    assert b.metrics["quality_ok"], b.metrics["checks"]


def test_default_clips_and_ids():
    assert synth.default_clips(["smallbox", "trashcan"], per_object=2, base_seed=5) == [
        ("smallbox", 5), ("smallbox", 6), ("trashcan", 5), ("trashcan", 6)]
    assert synth.clip_id("woodchair", 7) == "synth_woodchair_007"
    with pytest.raises(KeyError):
        synth.generate("no_such_object", 0)


def test_subject_height_and_clip_length(clips):
    for c in clips.values():
        assert 1.6 <= c.meta["height_m"] <= 1.9
        assert 6.0 <= c.metrics["duration_s"] <= 13.0  # max_duration 10 s, but never a carry below 1 m
    c = clips["smallbox"]
    assert c.meta["synthetic"] is True and c.meta["clip"] == "synth_smallbox_000" and c.fps == 30.0


# ----------------------------------------------------------------------------- schema
def _real_load_artifact(tmp_path):
    from fixtures.stages import run_stage
    from pipeline.store import ArtifactStore
    from stages import load

    unit = load.units(load.Params(), {})[0]
    return run_stage(load, ArtifactStore(str(tmp_path / "arts")), unit, "k" * 64)[0]


def test_schema_equals_the_real_load_artifact(clips, tmp_path):
    real = _real_load_artifact(tmp_path)
    c = clips["largebox"]
    assert isinstance(c, Clip)
    arrays = c.arrays()
    assert list(arrays) == list(real.array_names())
    for name, a in arrays.items():
        r = real[name]
        assert a.dtype == r.dtype, name
        assert a.shape[1:] == r.shape[1:], name
        assert a.shape[0] == c.n_frames
    stage_attrs = set(real.attrs) - {"schema_version"}  # the store adds schema_version to every artifact
    assert set(c.attr_values()) == stage_attrs, set(c.attr_values()) ^ stage_attrs
    assert c.attr_values()["synthetic"] is True and real.attrs["synthetic"] is False
    assert c.attr_values()["joint_names"] == real.attrs["joint_names"]
    assert c.attr_values()["joint_parents"] == real.attrs["joint_parents"]
    assert sorted(c.frames_table()) == sorted(real.table("frames").columns)
    # the same conventions: pelvis = root, body quats chain through dof_expmap
    np.testing.assert_array_equal(c.root_pos, c.joints[:, 0])
    np.testing.assert_array_equal(c.root_quat, c.body_quat[:, 0])
    from spatial.transforms import quat_angle, quat_from_axis_angle, quat_mul

    par = np.array(c.joint_parents[1:])
    Q = c.body_quat.astype(np.float64)
    chained = quat_mul(Q[:, par], quat_from_axis_angle(c.dof_expmap.astype(np.float64)))
    assert quat_angle(chained, Q[:, 1:]).max() < 1e-5


def test_npz_round_trip(clips, tmp_path):
    c = clips["trashcan"]
    p = c.save(tmp_path / "x" / f"{c.clip_id}.npz")
    with np.load(p, allow_pickle=False) as z:  # plain arrays and JSON strings: readable without pickles
        assert set(z.files) == {*Clip.array_names(), "fps", "meta", "metrics"}
    back = synth.SynthClip.load(p)
    for name, a in c.arrays().items():
        np.testing.assert_array_equal(back.arrays()[name], a)
        assert back.arrays()[name].dtype == a.dtype
    assert back.attr_values() == json.loads(json.dumps(c.attr_values()))
    assert back.meta["clip"] == c.clip_id and back.metrics["quality_ok"] == c.metrics["quality_ok"]


def test_cli_writes_clips(tmp_path):
    import typer
    from typer.testing import CliRunner

    from apps.synth_cli import synth as synth_cmd

    app = typer.Typer()
    app.command()(synth_cmd)
    app.command("other")(lambda: None)  # two commands: typer keeps `synth` as a subcommand
    res = CliRunner().invoke(app, ["synth", "--object", "trashcan", "--per-object", "1", "--seed", "3",
                                   "--out", str(tmp_path / "clips"), "--strict"])
    assert res.exit_code == 0, res.output
    clip = synth.SynthClip.load(tmp_path / "clips" / "synth_trashcan_003.npz")
    assert clip.meta["seed"] == 3 and (tmp_path / "clips" / "summary.json").is_file()
    bad = CliRunner().invoke(app, ["synth", "--object", "nope", "--out", str(tmp_path / "c2")])
    assert bad.exit_code == 2

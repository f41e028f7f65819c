"""The `annotate` stage (50 Hz resampling, velocities, contact labels) and `reference_library`."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fixtures.stages import run_stage
from fixtures.walkup import standing_interaction
from models import objects
from models.geometry import ObjectSDF
from models.kinematics import RobotKinematics, full_qpos
from models.robot import names
from pipeline.stage import StageError, UnitPlan
from pipeline.store import ArtifactStore
from schemas import MemorySource
from schemas.approach import Approach
from spatial.transforms import quat_from_yaw
from stages import annotate, reference_library

FPS = 30.0


def _approach(arrays: dict, attrs: dict) -> MemorySource:
    """An ``approach`` artifact in memory: the given arrays, the walk-up's planning arrays empty."""
    plan = {"footsteps": np.zeros((0, 4)), "path": np.zeros((0, 2)), "stance": np.zeros((0, 2), bool),
            "zmp": np.zeros((0, 2))}
    walk = {"source_stage": "refine_hands", "seam_source_index": 0, "backend_version": "test", "azimuth_index": 0,
            "azimuths": 1, "azimuth_rad": 0.0, "distance_m": 2.0, "heading_rad": 0.0}
    return MemorySource({**plan, **arrays}, {"schema": Approach.SCHEMA, **walk, **attrs}, "approach")


def _reference(clip: str, n: int = 61) -> MemorySource:
    """A standing robot turning at 0.5 rad/s with waving joints; the box touching the left palm from frame 30."""
    base = standing_interaction(n=1).qpos[0]
    t = np.arange(n) / FPS
    q = np.repeat(base[None], n, axis=0)
    q[:, 3:7] = quat_from_yaw(0.5 * t)
    q[:, 0] += 0.1 * t
    q[:, 7:] += 0.3 * np.sin(2 * t)[:, None] * 0.1
    fk = RobotKinematics(sites=names.FINGERTIP_SITES + names.PALM_SITES)(full_qpos(q))
    palm = fk.link(names.hand_name("left", "palm"))[0]
    obj = np.zeros((n, 7))
    obj[:, 3] = 1.0
    obj[:, :3] = palm + np.array([0.0, 3.0, 0.0])  # far away ...
    # ... then, from frame 30, the box centred on the palm side with the palm frame 1 cm from its surface
    # (solved on the box's SDF, so the fixture does not depend on the exact standing pose placo returns)
    sdf = ObjectSDF(objects.get("largebox"))
    u = np.array([0.0, 1.0, 0.0])
    t = np.full(n, 0.2)
    for _ in range(8):
        dist = sdf.sdf(-(u[None] * t[:, None]))  # palm in the (identity-oriented) object frame
        t += 0.01 - dist
    obj[30:, :3] = palm[30:] + u * t[30:, None]
    phase = np.r_[np.zeros(30, np.int8), np.ones(n - 30, np.int8)]
    arrays = {"qpos": q, "finger_qpos": np.zeros((n, 24)), "object_pose": obj, "phase": phase}
    attrs = {"fps": FPS, "object": "largebox", "seam_index": 30, "split": None, "backend": "lipm", "clip": clip}
    return _approach(arrays, attrs)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return ArtifactStore(str(tmp_path_factory.mktemp("annotate") / "arts"))


def run_annotate(store, unit, clip, src, key):
    return run_stage(annotate, store, UnitPlan(name=unit, clip=clip, inputs={"approach": [unit]}), key,
                     {"approach": {unit: src}})


@pytest.fixture(scope="module")
def annotated(store):
    return run_annotate(store, "sub3_largebox_003__az0", "sub3_largebox_003", _reference("sub3_largebox_003"), "a" * 64)


def test_resampled_to_50_hz_with_consistent_velocities(annotated):
    art, m = annotated
    n = art["qpos"].shape[0]
    assert n == 101 and art.attrs["fps"] == 50.0 and m["duration_s"] == pytest.approx(2.0)
    q, qv = np.asarray(art["qpos"]), np.asarray(art["qvel"], dtype=np.float64)
    t = np.arange(n) / 50.0
    np.testing.assert_allclose(qv[:, 6:], np.broadcast_to(0.06 * np.cos(2 * t)[:, None], (n, 29)), atol=2e-3)
    np.testing.assert_allclose(qv[:, :3], np.broadcast_to([0.1, 0.0, 0.0], (n, 3)), atol=1e-5)
    # yaw rate, pelvis frame
    np.testing.assert_allclose(qv[:, 3:6], np.broadcast_to([0.0, 0.0, 0.5], (n, 3)), atol=1e-5)
    # integrating the velocities reproduces the resampled joints (they are the interpolant's slopes)
    seg = np.floor(t * FPS + 1e-9).astype(int)
    same = seg[1:] == seg[:-1]
    np.testing.assert_allclose(((q[1:, 7:] - q[:-1, 7:]) * 50.0)[same], qv[:-1, 6:][same], atol=1e-5)
    op, ov = np.asarray(art["object_pose"], dtype=np.float64), np.asarray(art["object_vel"], dtype=np.float64)
    np.testing.assert_allclose(ov[52:-1, :3], (op[53:, :3] - op[51:-2, :3]) * 25.0, atol=0.02)  # after the jump
    assert art.attrs["seam_index"] == 50 and art["phase"][50] == 1 and art["phase"][49] == 0


def test_interaction_tempo_slows_only_the_interaction(store, annotated):
    """At tempo 0.5 the 1 s interaction lasts 2 s: frame 50 + 2k is the tempo-1 frame 50 + k, every
    interaction velocity (from the seam frame on) is half the captured one, the prefix is untouched."""
    full, _ = annotated
    art, m = run_stage(annotate, store, UnitPlan(name="slow__az0", clip="sub3_largebox_003",
                                                 inputs={"approach": ["slow__az0"]}), "b" * 64,
                       {"approach": {"slow__az0": _reference("sub3_largebox_003")}},
                       annotate.Params(interaction_tempo=0.5))
    n = art["qpos"].shape[0]
    assert n == 151 and m["duration_s"] == pytest.approx(3.0) and art.attrs["interaction_tempo"] == 0.5
    assert art.attrs["seam_index"] == 50 and full.attrs["interaction_tempo"] == 1.0
    q, q1 = np.asarray(art["qpos"], dtype=np.float64), np.asarray(full["qpos"], dtype=np.float64)
    np.testing.assert_array_equal(q[:51], q1[:51])
    np.testing.assert_allclose(q[50::2], q1[50:], atol=1e-6)
    np.testing.assert_allclose(np.asarray(art["object_pose"])[50::2], np.asarray(full["object_pose"])[50:], atol=1e-6)
    qv = np.asarray(art["qvel"], dtype=np.float64)
    src_t = np.r_[np.arange(50) / 50.0, 1.0 + (np.arange(50, n) / 50.0 - 1.0) * 0.5]  # captured time (s)
    slow = np.r_[np.ones(50), np.full(n - 50, 0.5)]  # the seam frame moves on slowly
    want = np.broadcast_to((0.06 * np.cos(2 * src_t) * slow)[:, None], (n, 29))
    np.testing.assert_allclose(qv[:, 6:], want, atol=2e-3)
    np.testing.assert_allclose(qv[50:, :3], np.broadcast_to([0.05, 0.0, 0.0], (n - 50, 3)), atol=1e-5)
    np.testing.assert_allclose(qv[50:, 3:6], np.broadcast_to([0.0, 0.0, 0.25], (n - 50, 3)), atol=1e-5)
    np.testing.assert_array_equal(qv[:50], np.asarray(full["qvel"], dtype=np.float64)[:50])
    # the velocities are still the slopes of the (slowed) interpolant
    seg = np.floor(np.where(np.arange(n) > 50, 30 + (np.arange(n) - 50) * 0.3, np.arange(n) * 0.6) + 1e-9)
    same = seg[1:] == seg[:-1]
    np.testing.assert_allclose(((q[1:, 7:] - q[:-1, 7:]) * 50.0)[same], qv[:-1, 6:][same], atol=1e-5)
    lab, lab1 = np.asarray(art["contact_label"]), np.asarray(full["contact_label"])
    np.testing.assert_array_equal(lab[50::2], lab1[50:])


def test_a_remade_carry_walk_keeps_its_pace_at_a_slow_tempo(store):
    """Rows in phase 2 (a carry re-made as the G1's walk) keep their own timing at tempo 0.5 (no ramp here);
    the captured interaction around them is slowed: source segments 30-38 and 50-59 at half speed, 39-49
    (into, through and out of the walk) at full speed."""
    src = _reference("sub3_largebox_003")
    phase = np.r_[np.zeros(30, np.int8), np.ones(10, np.int8), np.full(10, 2, np.int8), np.ones(11, np.int8)]
    src = MemorySource({**{k: src[k] for k in ("qpos", "finger_qpos", "object_pose", "footsteps", "path",
                                                "stance", "zmp")}, "phase": phase}, dict(src.attrs), "approach")
    art, m = run_stage(annotate, store, UnitPlan(name="carry__az0", clip="sub3_largebox_003",
                                                 inputs={"approach": ["carry__az0"]}), "c" * 64,
                       {"approach": {"carry__az0": src}}, annotate.Params(interaction_tempo=0.5, carry_ramp_s=0.0))
    seg_s = np.where((np.arange(60) >= 30) & ((np.arange(60) < 39) | (np.arange(60) >= 50)), 2.0, 1.0) / FPS
    t_src = np.r_[0.0, np.cumsum(seg_s)]  # output time of every source frame
    n = int(np.floor(t_src[-1] * 50.0 + 1e-9)) + 1
    assert art["qpos"].shape[0] == n and m["duration_s"] == pytest.approx((n - 1) / 50.0)
    u = np.interp(np.arange(n) / 50.0, t_src, np.arange(61.0))  # fractional source frame per output frame
    ph = np.asarray(art["phase"])
    np.testing.assert_array_equal(ph, phase[np.floor(u + 0.5 - 1e-9).astype(int).clip(0, 60)])
    # the root moves at 0.1 m/s as captured: full speed in the prefix and the walk, half in the slowed rows
    k = np.clip(np.floor(u + 1e-9).astype(int), 0, 59)
    want = 0.1 * np.where(seg_s[k] > 1.5 / FPS, 0.5, 1.0)
    np.testing.assert_allclose(np.asarray(art["qvel"])[:, 0], want, atol=1e-6)
    assert (ph == 2).sum() > 0 and art.attrs["seam_index"] == 50


def test_body_poses_come_from_the_shared_fk(annotated):
    art, _ = annotated
    np.testing.assert_allclose(art["link_pos"][:, 0], art["qpos"][:, :3], atol=1e-5)
    assert art["link_pos"].shape == (101, len(names.TRACKED_LINKS), 3)


def test_contact_labels_and_hand_gates(annotated):
    art, m = annotated
    lab = np.asarray(art["contact_label"])
    links = art.attrs["links"]
    lp, pel = links.index("left_hand_palm"), links.index("pelvis")
    assert set(np.unique(lab)) <= {-1, 0, 1}
    assert np.all(lab[:50, lp] == -1) and np.all(lab[51:, lp] == 1) and np.all(lab[:, pel] == -1)
    d = np.asarray(art["contact_distance"])
    np.testing.assert_array_equal(lab, (d < 0.02).astype(int) - (d > 0.10).astype(int))
    hand = np.asarray(art["hand_expected_contact"])
    assert hand[51:, 0].all() and not hand[:50, 0].any()
    assert m["left_hand_contact_frac"] > 0.95 and m["right_hand_contact_frac"] < 0.05
    assert art.attrs["split"] == "train"


def test_reference_library_indexes_by_split(store, annotated):
    test_art, _ = run_annotate(store, "sub10_largebox_049__az0", "sub10_largebox_049",
                               _reference("sub10_largebox_049", n=31), "b" * 64)
    arts = {"sub3_largebox_003__az0": annotated[0], "sub10_largebox_049__az0": test_art}
    lib, m = run_stage(reference_library, store, UnitPlan(name="all", clip="*"), "c" * 64, {"annotate": arts})
    idx = lib.table("references")
    assert list(idx.split) == ["test", "train"] and m["train_references"] == 1 and m["test_references"] == 1
    objs = lib.table("objects")
    assert set(objs.columns) >= {"object", "split", "references", "hours", "clips"}
    assert objs.hours.sum() == pytest.approx((2.0 + 1.0) / 3600)
    assert os.path.getsize(lib.file("reference_library.png")) > 5000


def test_reference_library_refuses_a_clip_in_both_splits(store, annotated):
    other = MemorySource({}, dict(annotated[0].attrs, split="test"), "other")
    other.metrics = annotated[0].metrics
    with pytest.raises(StageError, match="both splits"):
        run_stage(reference_library, store, UnitPlan(name="all", clip="*"), "d" * 64,
                  {"annotate": {"a": annotated[0], "b": other}})
    assert "d" * 64 not in store.keys("reference_library", "all")  # nothing stored


def test_the_walk_ramps_from_the_tempo_at_its_seams():
    """The walk's segments ramp linearly from the tempo at each captured frame to 1, ``ramp`` segments in."""
    from annotate.reference import segment_tempo

    phase = np.r_[np.zeros(3), np.ones(3), np.full(10, 2), np.ones(3)].astype(np.int8)
    got = segment_tempo(phase, 0.5, 4)
    want = np.r_[np.ones(3), 0.5, 0.5,  # the prefix (and 2 -> 3 into the interaction), two captured segments
                 0.5, 0.625, 0.75, 0.875, 1.0, 1.0, 1.0, 0.875, 0.75, 0.625, 0.5,  # the walk: 5 -> 6 ... 15 -> 16
                 0.5, 0.5]
    np.testing.assert_allclose(got, want)
    np.testing.assert_array_equal(segment_tempo(phase, 0.5, 0), np.r_[np.ones(3), 0.5, 0.5, np.ones(11), 0.5, 0.5])
    np.testing.assert_array_equal(segment_tempo(phase, 1.0, 4), np.ones(18))

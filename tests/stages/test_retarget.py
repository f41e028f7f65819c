"""The `retarget` stage end to end on a real clip, on degenerate input and with the reach adaptation."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fixtures.stages import run_clip, run_stage
from models import objects
from models.robot import names
from pipeline.stage import StageError
from pipeline.store import ArtifactStore
from retarget import HumanMotion, RetargetConfig
from retarget import retarget as retarget_clip
from retarget.reach import rest_heights, scale_object_height
from stages import load, retarget

CLIP = "sub10_largebox_049"


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return ArtifactStore(str(tmp_path_factory.mktemp("retarget") / "arts"))


@pytest.fixture(scope="module")
def load_art(store):
    unit = {u.name: u for u in load.units(load.Params(), {})}[CLIP]
    return run_stage(load, store, unit, "l" * 64)[0]


def run_retarget(store, art, params=None, key="r" * 64, unit=CLIP):
    return run_clip(retarget, store, unit, key, params, load=art)


@pytest.fixture(scope="module")
def result(store, load_art):
    return run_retarget(store, load_art)


def test_stage_end_to_end_on_a_real_clip(result, load_art):
    art, m = result
    T = load_art["joints"].shape[0]
    assert art["qpos"].shape == (T, 36) and art["qvel"].shape == (T, 35)
    assert art["object_pose"].shape == (T, 7) and art["finger_qpos"].shape == (T, 24)
    assert art["link_pos"].shape == (T, len(names.TRACKED_LINKS), 3)
    assert art["link_quat"].shape == (T, len(names.TRACKED_LINKS), 4)
    a = art.attrs
    assert a["joint_names"] == list(names.BODY_JOINTS) and a["fps"] == 30.0
    assert a["scaling"] == "ground_contact" and set(a["scale_factors"]) == {"root", "legs", "spine", "arms"}
    # the person carries the box at chest height, above the G1's shoulders: at the captured height the
    # robot would reach it on straight legs with its held stance soles off the floor, so the search
    # lowers it (least change) until they are on it
    sm = a["summary"]
    assert 0.5 <= a["object_height_scale"] < 1.0 and sm["reach_restored"]
    assert sm["reach_tried"][0][0] == 1.0 and sm["reach_tried"][0][1] < 0.9
    assert sm["stance_grounded_frac"] >= 0.9
    # exactly the stage's metrics, and their targets on this clip
    assert list(m) == list(retarget.METRIC_KEYS)
    assert m["infeasible_frames"] == 0 and m["joint_limit_violations"] == 0
    assert m["contact_preservation"] >= 0.9 and m["foot_slide_frac"] <= 0.10 and m["penetration_frac"] <= 0.05
    assert m["fps"] > 30  # a timing floor for loaded CI machines; the benchmark measures the target
    assert a["summary"]["self_penetration_frac"] <= 0.05  # robot vs robot, the pairs the simulation collides
    # the object's horizontal motion and orientation are kept; its height above rest is scaled (float32 storage)
    ref = np.asarray(load_art["object_pose"], dtype=np.float64)
    np.testing.assert_allclose(art["object_pose"][:, [0, 1, 3, 4, 5, 6]], ref[:, [0, 1, 3, 4, 5, 6]], atol=1e-6)
    np.testing.assert_allclose(art["object_pose"], scale_object_height(ref, a["object_height_scale"],
                                                                       objects.get("largebox")), atol=1e-5)
    # the stored link poses are the shared FK of the stored qpos: the pelvis link is the root pose
    np.testing.assert_allclose(art["link_pos"][:, 0], art["qpos"][:, :3], atol=1e-5)
    # finite-difference velocities match the joint trajectory
    np.testing.assert_allclose(art["qvel"][1:-1, 6:], (art["qpos"][2:, 7:] - art["qpos"][:-2, 7:]) * 15.0, atol=1e-4)
    df = art.table("frames")
    assert len(df) == T and {"qp_steps", "penetration_m", "left_hand_object_m", "left_palm_face"} <= set(df.columns)


def test_two_handed_grasps_use_opposite_faces(result):
    df = result[0].table("frames")
    both = (df.left_human_contact & df.right_human_contact).to_numpy()
    lf, rf = df.left_palm_face.to_numpy()[both], df.right_palm_face.to_numpy()[both]
    assert both.any() and np.all(lf == (rf ^ 1))


class _FakeArtifact:
    """Just what the stage reads from a load artifact (lets tests feed arrays the store would refuse)."""

    def __init__(self, art, **override):
        self._arrays = {k: np.asarray(art[k]) for k in ("joints", "body_quat", "contact", "object_pose")}
        self._arrays.update(override)
        self.attrs = dict(art.attrs)

    def __getitem__(self, k):
        return self._arrays[k]

    def __contains__(self, k):
        return k in self._arrays


@pytest.mark.parametrize("case, needle", [
    ("nan", "NaN/Inf joint positions (first at frame 7, joint L_Knee)"),
    ("zero_bone", "zero-length bone R_Elbow->R_Wrist at frame 3"),
    ("teleport", "root teleports"),
])
def test_degenerate_human_motion_fails_the_unit_clearly(store, load_art, case, needle):
    j = np.array(load_art["joints"], dtype=np.float64)
    if case == "nan":
        j[7, 2, 0] = np.nan
    elif case == "zero_bone":
        j[3, 36] = j[3, 35]
    else:
        j[50:, :, 0] += 1.5
    bad = _FakeArtifact(load_art, joints=j)
    with pytest.raises(StageError) as e:
        run_retarget(store, bad, key=case[0] * 64, unit="sub10_largebox_999")
    assert needle in str(e.value) and "sub10_largebox_999" in str(e.value) and "degenerate" in str(e.value)
    assert store.keys("retarget", "sub10_largebox_999") == []


def test_unknown_object_is_a_clear_error(store, load_art):
    bad = _FakeArtifact(load_art)
    bad.attrs["object"] = "teapot"
    with pytest.raises(StageError, match="object 'teapot' is not in the object library"):
        run_retarget(store, bad, key="t" * 64, unit="sub10_teapot_001")


def _motion(art, frames: slice) -> HumanMotion:
    a = art.attrs
    return HumanMotion(joints=np.asarray(art["joints"], dtype=np.float64)[frames],
                       body_quat=np.asarray(art["body_quat"], dtype=np.float64)[frames],
                       contact=np.asarray(art["contact"])[frames],
                       object_pose=np.asarray(art["object_pose"], dtype=np.float64)[frames],
                       joint_names=tuple(a["joint_names"]), joint_parents=tuple(a["joint_parents"]),
                       fps=float(a["fps"]), height_m=float(a["height_m"]))


def test_object_height_adapts_only_when_contacts_are_out_of_reach(load_art):
    """The box raised 0.9 m above its captured height (far above the G1's reach) while the human
    keeps holding it: ``adapt`` lowers it by the least factor that restores the contacts, and the
    trajectory it reports is the one it used; ``preserve`` keeps it and loses the contacts."""
    m = _motion(load_art, slice(150, 200))  # the box is carried high
    obj = objects.get(load_art.attrs["object"])
    pose = m.object_pose.copy()
    z0 = rest_heights(pose, obj)
    raised = pose.copy()
    raised[:, 2] = z0 + 1.7 * (pose[:, 2] - z0)
    lifted = replace(m, object_pose=raised, joints=m.joints, body_quat=m.body_quat)
    adapt = retarget_clip(lifted, obj.name, RetargetConfig(reach_steps=3))
    keep = retarget_clip(lifted, obj.name, RetargetConfig(object_reach="preserve"))
    assert keep.metrics["object_height_scale"] == 1.0 and keep.metrics["contact_preservation"] < 0.9
    f = adapt.metrics["object_height_scale"]
    assert 0.5 <= f < 1.0 and adapt.metrics["contact_preservation"] >= 0.9 and adapt.reach.restored
    np.testing.assert_allclose(adapt.object_pose[:, 2] - z0, f * (raised[:, 2] - z0), atol=1e-9)
    np.testing.assert_allclose(adapt.object_pose[:, [0, 1, 3, 4, 5, 6]], raised[:, [0, 1, 3, 4, 5, 6]])


def test_height_table_scaling_tracks_the_scaled_pelvis_height(load_art):
    m = _motion(load_art, slice(0, 60))
    free = retarget_clip(m, "largebox", RetargetConfig())
    table = retarget_clip(m, "largebox", RetargetConfig(scaling="height_table"))
    s = table.scales
    assert len(set(s.values())) == 4 and len(set(free.scales.values())) == 1  # per segment vs uniform
    target_z = s["root"] * m.joints[:, 0, 2]
    assert np.abs(table.qpos[:, 2] - target_z).mean() < 0.06
    for r in (free, table):
        assert r.metrics["infeasible_frames"] == 0 and r.metrics["joint_limit_violations"] == 0


def test_palm_lead_in_starts_where_the_palm_is(store):
    """A synthetic pick-up whose scaled human arm holds the palm ~20 cm above the box when the lead-in
    to the grip begins: the lead-in brings the palm in over its frames instead of in one (a palm target
    switched on at full weight there makes the IK drop the pelvis 13 cm in one frame)."""
    params = load.Params(source="synthetic", synthetic_objects=["largebox"], synthetic_per_object=1)
    unit = next(u for u in load.units(params, {}) if u.name == "synth_largebox_000")
    art = run_stage(load, store, unit, "s" * 64, params=params)[0]
    onset = int(np.flatnonzero((np.asarray(art["contact"]) == 1).any(axis=1))[0])
    m = _motion(art, slice(0, onset + 5))
    res = retarget_clip(m, "largebox", RetargetConfig(object_reach="preserve"))
    lead = slice(onset - RetargetConfig().approach_frames - 1, onset + 1)
    step = np.abs(np.diff(res.qpos[lead, 2]))
    assert step.max() < 0.08, step.round(3)

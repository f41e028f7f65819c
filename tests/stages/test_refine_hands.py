"""The `refine_hands` stage end to end on a real clip: fixed pelvis and legs, pass-through, failures."""

from __future__ import annotations

import numpy as np
import pytest

from fixtures.stages import run_clip, run_stage
from grasp import problem as grasp_problem
from grasp.metrics import METRIC_KEYS
from grasp.problem import relaxed_fingers
from grasp.refine import RefineConfig
from grasp.targets import fingertip_targets
from models import objects
from models.robot import names
from pipeline.store import ArtifactStore
from retarget.contacts import to_object_frame
from stages import load, refine_hands, retarget

CLIP = "sub10_largebox_049"
SOLVE = slice(60, 100)  # frames kept for a fast run (contact and no-contact ones)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return ArtifactStore(str(tmp_path_factory.mktemp("refine") / "arts"))


class _Sliced:
    """An artifact view with the frame axis cut to ``SOLVE`` (keeps the test fast)."""

    def __init__(self, art):
        self._a, self.attrs = art, art.attrs

    def __repr__(self) -> str:
        return f"{self._a!r}[{SOLVE.start}:{SOLVE.stop}]"

    def __getitem__(self, k):
        return np.asarray(self._a[k])[SOLVE]

    def __contains__(self, k):
        return k in self._a

    def array_attrs(self, k):
        return self._a.array_attrs(k)

    def table(self, k):
        return self._a.table(k).iloc[SOLVE]

    def file(self, k):
        return self._a.file(k)


@pytest.fixture(scope="module")
def run(store, monkeypatch_module):
    plan = {u.name: u for u in load.units(load.Params(), {})}[CLIP]
    la, _ = run_stage(load, store, plan, "l" * 64)
    ra, _ = run_clip(retarget, store, CLIP, "r" * 64, load=la)
    rs, ls = _Sliced(ra), _Sliced(la)
    label_frames = np.flatnonzero((np.asarray(ls["contact"]) == 1).any(axis=1))
    inject = int(label_frames[len(label_frames) // 2])
    builds = []
    orig = grasp_problem.GraspProblem.__init__

    def counting(self, *a, **k):
        builds.append(1)
        orig(self, *a, **k)

    monkeypatch_module.setattr(grasp_problem.GraspProblem, "__init__", counting)
    params = refine_hands.Params(hold_frames=4)
    cfg = RefineConfig(problem=refine_hands._config(params).problem, inject_failure=(inject,))
    monkeypatch_module.setattr(refine_hands, "_config", lambda p: cfg)
    art, m = run_clip(refine_hands, store, CLIP, "f" * 64, params, retarget=rs, load=ls)
    return art, m, rs, inject, builds, ls


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_end_to_end_outputs_and_metrics(run):
    art, m, rs, _, builds, _ = run
    t = SOLVE.stop - SOLVE.start
    assert art["qpos"].shape == (t, 36) and art["finger_actuated"].shape == (t, 12)
    assert art["finger_qpos"].shape == (t, 24) and art["robot_qpos"].shape == (t, names.NQ_ROBOT)
    assert art["tip_label"].shape == (t, 10) and art["status"].shape == (t,)
    assert list(m) == list(METRIC_KEYS)
    assert builds == [1]  # the NLP is built once for the clip, never per frame
    for k in ("qpos", "finger_qpos", "robot_qpos", "qhat", "qfc_exact", "tip_sdf"):
        assert np.all(np.isfinite(art[k])), k
    ok = np.asarray(art["status"]) == 1
    assert ok.sum() > 10
    assert m["tip_dist_mean_mm"] < 10
    assert m["qfc_positive_frac"] >= 0.7
    assert m["hold_rate"] is not None and m["hold_rate_ik"] is not None
    assert len(art.table("frames")) == t and len(art.table("hold")) == 4


def test_targets_follow_the_object_where_retarget_lowered_it(run):
    """On this clip retarget lowers the carried box (its reach adaptation); the fingertip and palm targets
    are the points of the object the human hand is at, so in the object's frame they equal the targets
    computed from the human joints and the captured object pose."""
    art, _, rs, _, _, la = run
    assert rs.attrs["object_height_scale"] < 1.0
    used, captured = np.asarray(rs["object_pose"], dtype=np.float64), np.asarray(la["object_pose"], dtype=np.float64)
    assert np.abs(used[:, 2] - captured[:, 2]).max() > 0.02  # in these frames the box is 2-3 cm lower
    obj = objects.get(rs.attrs["object"])
    tg = fingertip_targets(np.asarray(la["joints"], dtype=np.float64), np.asarray(la["contact"]),
                           tuple(la.attrs["joint_names"]), captured, obj)
    lab = np.asarray(art["tip_label"], dtype=bool)
    assert lab.any()
    np.testing.assert_array_equal(lab, tg.label)
    stored = to_object_frame(np.asarray(art["tip_target"], dtype=np.float64), used)
    np.testing.assert_allclose(stored[lab], to_object_frame(tg.target, captured)[lab], atol=2e-4)
    palm = np.asarray(art["palm_label"], dtype=bool)
    assert palm.any()
    stored = to_object_frame(np.asarray(art["palm_target"], dtype=np.float64), used)
    np.testing.assert_allclose(stored[palm], to_object_frame(tg.palm_target, captured)[palm], atol=2e-4)


def test_pelvis_legs_and_waist_stay_exactly_at_ik(run):
    art, _, rs, _, _, _ = run
    q, q_ik = np.asarray(art["qpos"]), np.asarray(rs["qpos"])
    fixed = [0, 1, 2, 3, 4, 5, 6] + [7 + names.BODY_JOINTS.index(j) for j in names.LEG_JOINTS + names.WAIST_JOINTS]
    assert np.array_equal(q[:, fixed], q_ik[:, fixed])
    arm = [7 + names.BODY_JOINTS.index(j) for j in names.ARM_JOINTS]
    assert np.abs(q[:, arm] - q_ik[:, arm]).max() > 1e-3  # the arms did move


def test_no_contact_frames_pass_through_relaxed_and_are_counted(run):
    art, m, rs, _, _, _ = run
    status = np.asarray(art["status"])
    lab = np.asarray(art["tip_label"])
    passed = ~lab.any(axis=1)
    assert passed.any(), "the slice must contain no-contact frames"
    assert np.all(status[passed] == 0) and m["pass_frames"] == int(passed.sum())
    # pass-through: relaxed fingers and the IK arms, except where the relaxed hand would be
    # inside the object (then one label-free solve moves it out; solver status "pass/...")
    plain = passed & np.array([s == "pass" for s in art.table("frames")["solver"]])
    assert plain.any()
    np.testing.assert_allclose(np.asarray(art["finger_actuated"])[plain], np.tile(relaxed_fingers(), (plain.sum(), 1)))
    arm = [7 + names.BODY_JOINTS.index(j) for j in names.ARM_JOINTS]
    np.testing.assert_array_equal(np.asarray(art["qpos"])[plain][:, arm], np.asarray(rs["qpos"])[plain][:, arm])
    # outside the injected failure (which keeps the IK hand, penetrating or not) no fingertip is inside
    sdf = np.asarray(art["tip_sdf"])[status != 2]
    assert -sdf.min() < 3e-3, (np.unravel_index(np.argmin(sdf), sdf.shape), sdf.min())


def test_a_solver_failure_keeps_ik_and_is_flagged(run):
    art, m, rs, inject, _, _ = run
    status = np.asarray(art["status"])
    assert status[inject] == 2 and m["failed_frames"] == 1
    arm = [7 + names.BODY_JOINTS.index(j) for j in names.ARM_JOINTS]
    np.testing.assert_array_equal(np.asarray(art["qpos"])[inject, arm], np.asarray(rs["qpos"])[inject, arm])
    assert not np.asarray(art["qhat_valid"])[inject]
    assert art.table("frames")["status"][inject] == "failed"


def test_output_is_a_drop_in_source_for_approach(run):
    """``stages.approach`` reads qpos, finger_qpos, object_pose and attrs fps, object from its
    ``source_stage``: refine_hands writes them with retarget's names, shapes and meaning."""
    from stages import approach

    art, _, rs, _, _, _ = run
    t = SOLVE.stop - SOLVE.start
    assert art["qpos"].shape == (t, 36) and art["finger_qpos"].shape == (t, 24)
    assert art["object_pose"].shape == (t, 7)
    np.testing.assert_array_equal(np.asarray(art["object_pose"]), np.asarray(rs["object_pose"]))
    assert art.attrs["fps"] == float(rs.attrs["fps"]) and art.attrs["object"] == rs.attrs["object"]
    assert list(art.attrs["finger_joint_names"]) == list(names.HAND_JOINTS)
    inter, seam = approach._interaction(art, CLIP, 1.0)  # what approach's run() calls on its source
    assert inter.qpos.shape[1] == 36 and inter.finger_qpos.shape == (t - seam, 24)
    assert inter.object_name == rs.attrs["object"] and inter.fps == float(rs.attrs["fps"])
    # the palm targets the refinement used travel with the artifact
    pl = np.asarray(art["palm_label"])
    assert pl.shape == (t, 2) and np.asarray(art["palm_target"]).shape == (t, 2, 3)

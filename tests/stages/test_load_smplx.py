"""The `load` stage on SMPL-X parameter clips (synthetic body model, see smplx_synth.py; bad input in
test_load_smplx_errors.py).

Forward kinematics is checked against an independent computation written here
with SciPy rotations (not the project's maths and not `smplx`), and the model
reader against the `smplx` package's own SMPLX class on a full-size layout.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from smplx_synth import (
    AMASS_ROOT,
    REST_JOINTS,
    SMPLX_PARENTS,
    STAND_TRANS,
    make_folder,
    model_arrays,
    params_for,
    run_load,
    standing,
    write_model,
)

from models.assets import omomo_demo_dir
from stages import load

# SMPL-H joint -> SMPL-X joint, written out independently of data/human/smplx_to_smplh.yaml
SMPLH_FROM_SMPLX = [0, 1, 4, 7, 10, 2, 5, 8, 11, 3, 6, 9, 12, 15, 13, 16, 18, 20, *range(25, 40),
                    14, 17, 19, 21, *range(40, 55)]
# SMPL-H body axes (x forward, y left, z up) in SMPL-X joint-frame coordinates (x left, y up, z forward)
BODY_AXES = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]).T


@pytest.fixture
def smplx_folder(tmp_path):
    return make_folder(tmp_path)


def independent_fk(arrays, pose, trans, betas=None):
    """World joints (T, 55, 3) and orientations (T, 55, 3, 3) by the textbook recursion."""
    v = arrays["v_template"].copy()
    if betas is not None:
        b = np.zeros(10)
        b[: min(10, len(betas))] = betas[:10]
        v = v + np.einsum("vcs,s->vc", arrays["shapedirs"][:, :, :10], b)
    rest = arrays["J_regressor"] @ v
    t_n = pose.shape[0]
    local = Rotation.from_rotvec(pose.reshape(-1, 3)).as_matrix().reshape(t_n, 55, 3, 3)
    g = np.zeros((t_n, 55, 3, 3))
    p = np.zeros((t_n, 55, 3))
    for i, par in enumerate(SMPLX_PARENTS):
        if par < 0:
            g[:, i] = local[:, i]
            p[:, i] = rest[i] + trans
        else:
            g[:, i] = g[:, par] @ local[:, i]
            p[:, i] = p[:, par] + np.einsum("tij,j->ti", g[:, par], rest[i] - rest[par])
    return p, g


def expected_body(arrays, pose, trans, betas=None):
    p, g = independent_fk(arrays, pose, trans, betas)
    rot = g[:, SMPLH_FROM_SMPLX] @ BODY_AXES
    q = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_quat().reshape(pose.shape[0], 52, 4)
    return p[:, SMPLH_FROM_SMPLX], q[..., [3, 0, 1, 2]]


def same_rotation(a, b, atol=1e-5):
    d = np.abs(np.sum(a * b, axis=-1))
    return np.all(np.abs(d - 1.0) < atol)


def random_pose(rng, t_n, scale=0.4):
    pose = rng.normal(0, scale, (t_n, 55, 3))
    pose[:, 0] = AMASS_ROOT + rng.normal(0, 0.1, (t_n, 3))
    return pose


# --------------------------------------------------------------------------- kinematics
def test_zero_pose_gives_the_regressed_rest_joints(tmp_path, smplx_folder):
    t_n = 4
    pose = np.zeros((t_n, 55, 3))
    trans = np.tile([0.3, -0.2, 0.1], (t_n, 1))
    smplx_folder.clip("sub1_box_001", pose, trans)
    art, m = run_load(tmp_path, params_for(smplx_folder), "sub1_box_001")
    rest = model_arrays()["J_regressor"] @ model_arrays()["v_template"]
    np.testing.assert_allclose(art["joints"], np.broadcast_to(rest[SMPLH_FROM_SMPLX] + trans[0], (t_n, 52, 3)),
                               atol=1e-6)
    np.testing.assert_allclose(rest, REST_JOINTS, atol=1e-12)
    # at rest every body frame is the SMPL-H convention expressed in the model frame
    q_rest = Rotation.from_matrix(BODY_AXES).as_quat()[[3, 0, 1, 2]]
    assert same_rotation(art["body_quat"], q_rest)
    np.testing.assert_allclose(art["dof_expmap"], 0.0, atol=1e-6)
    np.testing.assert_allclose(art["root_pos"], art["joints"][:, 0])
    np.testing.assert_allclose(art["root_quat"], art["body_quat"][:, 0])
    assert m["frames"] == t_n and art.attrs["fps"] == 30.0


def test_random_poses_match_independent_fk(tmp_path, smplx_folder):
    rng = np.random.default_rng(1)
    t_n = 6
    pose, trans, betas = random_pose(rng, t_n), rng.normal(0, 0.5, (t_n, 3)), rng.normal(0, 1, 16)
    smplx_folder.clip("sub2_box_001", pose, trans, betas=betas, split=True)
    art, _ = run_load(tmp_path, params_for(smplx_folder), "sub2_box_001")
    joints, quat = expected_body(model_arrays(), pose, trans, betas)
    np.testing.assert_allclose(art["joints"], joints, atol=2e-6)
    assert same_rotation(art["body_quat"].astype(np.float64), quat)
    # dof_expmap is each body relative to its parent, in the artifact's body frames
    parents = art.attrs["joint_parents"]
    rb = Rotation.from_quat(quat[..., [1, 2, 3, 0]].reshape(-1, 4)).as_matrix().reshape(t_n, 52, 3, 3)
    for i in range(1, 52):
        loc = np.swapaxes(rb[:, parents[i]], -1, -2) @ rb[:, i]
        np.testing.assert_allclose(Rotation.from_rotvec(art["dof_expmap"][:, i - 1]).as_matrix(), loc, atol=2e-5)
    # quaternions are continuous in time
    assert (np.sum(art["body_quat"][1:] * art["body_quat"][:-1], axis=-1) >= 0).all()


def test_one_joint_rotation_moves_exactly_its_descendants(tmp_path, smplx_folder):
    t_n = 2
    pose = standing(t_n)
    pose[1, 18] = [0.0, 0.0, np.pi / 2]  # left elbow, frame 1 only
    smplx_folder.clip("sub1_box_002", pose, np.tile(STAND_TRANS, (t_n, 1)))
    art, _ = run_load(tmp_path, params_for(smplx_folder), "sub1_box_002")
    names = art.attrs["joint_names"]
    moved = np.linalg.norm(art["joints"][1] - art["joints"][0], axis=1) > 1e-6
    turned = np.abs(np.abs(np.sum(art["body_quat"][1] * art["body_quat"][0], axis=-1)) - 1) > 1e-6
    fingers = ("Index", "Middle", "Pinky", "Ring", "Thumb")
    below = {"L_Wrist"} | {n for n in names if n.startswith("L_") and n[2:-1] in fingers}
    assert {names[i] for i in np.flatnonzero(moved)} == below
    assert {names[i] for i in np.flatnonzero(turned)} == below | {"L_Elbow"}
    # the forearm (26 cm) swings 90 degrees about the elbow: the wrist moves by 26 * sqrt(2) cm
    assert np.linalg.norm(art["joints"][1, 17] - art["joints"][0, 17]) == pytest.approx(0.26 * np.sqrt(2), abs=1e-5)


def test_body_frames_follow_the_intermimic_convention(tmp_path, smplx_folder):
    """Bone offsets in the parent's body frame point the same way as in the real OMOMO .pt clips."""
    smplx_folder.clip("sub1_box_003", standing(2), np.tile(STAND_TRANS, (2, 1)))
    art, _ = run_load(tmp_path, params_for(smplx_folder), "sub1_box_003")
    real, _ = run_load(tmp_path / "real", load.Params(), "sub3_largebox_003")
    for art_ in (art, real):
        names, parents = art_.attrs["joint_names"], art_.attrs["joint_parents"]
        j, q = art_["joints"][0].astype(np.float64), art_["body_quat"][0].astype(np.float64)
        r = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
        for child, axis, sign in (("Torso", 2, 1), ("L_Knee", 2, -1), ("L_Elbow", 1, 1), ("R_Elbow", 1, -1),
                                  ("L_Toe", 0, 1)):
            i = names.index(child)
            off = r[parents[i]].T @ (j[i] - j[parents[i]])
            assert int(np.argmax(np.abs(off))) == axis and np.sign(off[axis]) == sign, (art_.attrs["clip"], child, off)
    # standing upright in the world: head above pelvis above toes
    z = art["joints"][0, :, 2]
    names = art.attrs["joint_names"]
    assert z[names.index("Head")] > z[names.index("Pelvis")] > z[names.index("L_Toe")] >= 0.0


def test_matches_the_smplx_package_model_class(tmp_path):
    """Our reader + smplx.lbs agree with smplx.SMPLX (hand means, pose order) on a full-size layout."""
    import smplx
    import torch

    from motion.smplx_model import forward, load_model

    path = tmp_path / "SMPLX_NEUTRAL.npz"
    arrays = write_model(path, n_vertices=10475, posedirs_scale=1e-2)
    rng = np.random.default_rng(3)
    t_n = 3
    pose, trans, betas = random_pose(rng, t_n), rng.normal(0, 0.3, (t_n, 3)), rng.normal(0, 1, 10)
    model = load_model(path)
    assert model.n_vertices == 10475 and model.n_shape == 10
    for flat in (True, False):
        ref = smplx.SMPLX(str(path), use_pca=False, flat_hand_mean=flat, batch_size=t_n, num_betas=10)
        f = lambda a: torch.as_tensor(a, dtype=torch.float32)
        out = ref(betas=f(np.tile(betas, (t_n, 1))), global_orient=f(pose[:, 0]),
                  body_pose=f(pose[:, 1:22].reshape(t_n, -1)),
                  jaw_pose=f(pose[:, 22]), leye_pose=f(pose[:, 23]), reye_pose=f(pose[:, 24]),
                  left_hand_pose=f(pose[:, 25:40].reshape(t_n, -1)), right_hand_pose=f(pose[:, 40:].reshape(t_n, -1)),
                  transl=f(trans), expression=torch.zeros(t_n, 10))
        ours_pose = pose.copy()
        if not flat:
            ours_pose[:, 25:] += model.hands_mean.reshape(30, 3)
        fk = forward(model, betas, ours_pose, trans, vertex_index=slice(None))
        np.testing.assert_allclose(fk.joints, out.joints[:, :55].detach().numpy(), atol=2e-5)
        np.testing.assert_allclose(fk.vertices, out.vertices.detach().numpy(), atol=2e-4)
    ind, _ = independent_fk(arrays, ours_pose, trans, betas)  # the last run: hand means added
    np.testing.assert_allclose(fk.joints, ind, atol=1e-6)


def test_height_is_the_rest_mesh_extent_and_scales_with_the_template(tmp_path, smplx_folder):
    t_n = 3
    smplx_folder.clip("sub1_box_004", standing(t_n), np.tile(STAND_TRANS, (t_n, 1)), gender="neutral")
    smplx_folder.clip("sub1_box_005", standing(t_n), np.tile(STAND_TRANS, (t_n, 1)), gender="male")
    betas = np.zeros(16)
    betas[0] = 1.0  # +5 % along the up axis
    smplx_folder.clip("sub1_box_006", standing(t_n), np.tile(STAND_TRANS, (t_n, 1)), betas=betas)
    params = params_for(smplx_folder)
    h = {c: run_load(tmp_path, params, c)[1]["height_m"] for c in ("sub1_box_004", "sub1_box_005", "sub1_box_006")}
    v = model_arrays()["v_template"][:, 1]
    assert h["sub1_box_004"] == pytest.approx(v.max() - v.min()) == pytest.approx(1.68)
    assert h["sub1_box_005"] == pytest.approx(1.1 * h["sub1_box_004"])  # SMPLX_MALE is the template x 1.1
    shaped = v + model_arrays()["shapedirs"][:, 1] @ np.r_[1.0, np.zeros(9), np.zeros(10)]
    assert h["sub1_box_006"] == pytest.approx(shaped.max() - shaped.min())
    assert h["sub1_box_006"] == pytest.approx(1.05 * 1.68, abs=0.01)


# --------------------------------------------------------------------------- rates, frames, tracks
def test_resampling_to_30_fps_slerps_before_kinematics(tmp_path, smplx_folder):
    """A constant-rate elbow turn and a straight walk at 20 Hz land exactly on the 30 Hz frames."""
    src_fps, t_n, omega, v = 20.0, 21, 1.5, np.array([0.4, -0.2, 0.0])
    t_src = np.arange(t_n) / src_fps
    pose = standing(t_n)
    pose[:, 18] = np.outer(omega * t_src, [0.0, 0.6, 0.8])
    trans = STAND_TRANS + np.outer(t_src, v)
    smplx_folder.clip("sub1_box_007", pose, trans, fps=src_fps,
                      track={"position": np.outer(t_src, v) + [0, -1, 0.1],
                             "axis_angle": np.outer(t_src, [0, 0, 0.5]), "quat_wxyz": None})
    art, m = run_load(tmp_path, params_for(smplx_folder), "sub1_box_007")
    t_out = np.arange(31) / 30.0
    assert m["frames"] == 31 and art.attrs["fps"] == 30.0 and m["duration_s"] == pytest.approx(1.0)
    pose_out = standing(31)
    pose_out[:, 18] = np.outer(omega * t_out, [0.0, 0.6, 0.8])
    joints, quat = expected_body(model_arrays(), pose_out, STAND_TRANS + np.outer(t_out, v))
    np.testing.assert_allclose(art["joints"], joints, atol=2e-6)
    assert same_rotation(art["body_quat"].astype(np.float64), quat)
    np.testing.assert_allclose(art["object_pose"][:, :3], np.outer(t_out, v) + [0, -1, 0.1], atol=1e-6)
    yaw = Rotation.from_quat(art["object_pose"][:, [4, 5, 6, 3]]).as_rotvec()[:, 2]
    np.testing.assert_allclose(yaw, 0.5 * t_out, atol=1e-6)
    assert art.attrs["provenance"]["resampled"] and art.attrs["provenance"]["source_fps"] == 20.0


def test_sixty_fps_keeps_every_other_frame(tmp_path, smplx_folder):
    rng = np.random.default_rng(5)
    pose, trans = random_pose(rng, 9), rng.normal(0, 0.3, (9, 3))
    smplx_folder.clip("sub1_box_008", pose, trans, fps=60.0)
    art, m = run_load(tmp_path, params_for(smplx_folder), "sub1_box_008")
    joints, _ = expected_body(model_arrays(), pose[::2], trans[::2])
    assert m["frames"] == 5
    np.testing.assert_allclose(art["joints"], joints, atol=2e-6)


def test_y_up_data_is_turned_to_z_up(tmp_path, smplx_folder):
    t_n = 2
    smplx_folder.clip("sub1_box_009", np.zeros((t_n, 55, 3)), np.zeros((t_n, 3)),
                      track={"position": np.tile([0.0, 0.1, -1.0], (t_n, 1))})
    art, _ = run_load(tmp_path, params_for(smplx_folder, smplx_up_axis="y"), "sub1_box_009")
    names = art.attrs["joint_names"]
    j = art["joints"][0]
    np.testing.assert_allclose(j[0], [0, 0, 0.95], atol=1e-6)  # model y -> world z
    assert j[names.index("Head"), 2] > 1.5 and j[names.index("L_Toe"), 2] < 0.05
    np.testing.assert_allclose(art["object_pose"][0, :3], [0, 1.0, 0.1], atol=1e-6)  # y-up (0, .1, -1) -> z-up
    q = art["body_quat"][0, 0].astype(np.float64)
    root = Rotation.from_matrix(Rotation.from_rotvec(AMASS_ROOT).as_matrix() @ BODY_AXES)
    assert same_rotation(q, root.as_quat()[[3, 0, 1, 2]])


def test_sidecar_formats_and_rotation_encodings_agree(tmp_path, smplx_folder):
    t_n = 4
    rv = np.outer(np.linspace(0, 1, t_n), [0.2, -0.4, 1.0])
    q = Rotation.from_rotvec(rv).as_quat()[:, [3, 0, 1, 2]]
    pos = np.tile([0.2, -0.8, 0.3], (t_n, 1))
    for name, sidecar, track in (("sub1_box_010", ".object.json", {"quat_wxyz": q}),
                                 ("sub1_box_011", ".object.npz", {"quat_wxyz": None, "axis_angle": rv})):
        smplx_folder.clip(name, standing(t_n), np.tile(STAND_TRANS, (t_n, 1)), sidecar=sidecar,
                          track={"position": pos, **track})
    params = params_for(smplx_folder)
    a, _ = run_load(tmp_path, params, "sub1_box_010")
    b, _ = run_load(tmp_path, params, "sub1_box_011")
    np.testing.assert_allclose(a["object_pose"], b["object_pose"], atol=1e-6)
    np.testing.assert_allclose(a["object_pose"][:, 3:], q, atol=1e-6)


# --------------------------------------------------------------------------- contact labels
def box_sdf(p, center, half):
    q = np.abs(p - center) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def test_contact_labels_derived_from_skin_distance(tmp_path, smplx_folder):
    """Left fingertips touch a 20 cm box for 3 frames, then it is moved 0.5 m away."""
    t_n = 6
    center = np.tile([0.95, 0.0, 1.41], (t_n, 1))  # face at x = 0.85, fingertips reach 0.848
    center[3:, 0] += 0.5
    smplx_folder.clip("sub1_box_012", standing(t_n), np.tile(STAND_TRANS, (t_n, 1)), track={"position": center})
    art, m = run_load(tmp_path, params_for(smplx_folder), "sub1_box_012")
    c = art["contact"]
    names = art.attrs["joint_names"]
    # independent expectation: every skin vertex of each body (rigid octahedra), analytic box distance
    arrays = model_arrays()
    joints, g = independent_fk(arrays, standing(t_n), np.tile(STAND_TRANS, (t_n, 1)))
    owner = np.repeat(np.arange(55), 6)  # rigid octahedra: vertex = joint + its rotated rest offset
    world = joints[:, owner] + np.einsum("tvij,vj->tvi", g[:, owner], arrays["v_template"] - REST_JOINTS[owner])
    d = box_sdf(world, center[:, None], 0.1)
    body_of = {x: k for k, x in enumerate(SMPLH_FROM_SMPLX)} | {22: 13, 23: 13, 24: 13}
    want = np.full((t_n, 52), np.inf)
    for v, o in enumerate(owner):
        want[:, body_of[o]] = np.minimum(want[:, body_of[o]], d[:, v])
    expect = np.where(want <= 0.02, 1, np.where(want > 0.10, -1, 0))
    np.testing.assert_array_equal(c, expect)
    tips = [names.index(f"L_{f}3") for f in ("Index", "Middle", "Pinky", "Ring")]
    assert (c[:3, tips] == 1).all() and (c[3:] == -1).all()
    assert c[0, names.index("L_Index2")] == 0 and c[0, names.index("L_Wrist")] == -1
    np.testing.assert_array_equal(art["object_contact"], [1, 1, 1, 0, 0, 0])
    assert m["hand_contact_frac"] == pytest.approx(0.5)
    prov = art.attrs["provenance"]["contact"]
    assert prov["delta_contact_m"] == 0.02 and prov["delta_far_m"] == 0.10 and "mesh" in prov["object_sdf"]
    # thresholds are params
    art2, _ = run_load(tmp_path / "b", params_for(smplx_folder, contact_delta=0.03, contact_far=0.05), "sub1_box_012")
    assert art2["contact"][0, names.index("L_Index2")] == 1


def test_contact_labels_in_the_file_are_kept(tmp_path, smplx_folder):
    t_n = 3
    labels = np.zeros((t_n, 52), dtype=np.int8)
    labels[:, 17] = 1
    labels[:, 0] = -1
    smplx_folder.clip("sub1_box_013", standing(t_n), np.tile(STAND_TRANS, (t_n, 1)), contact=labels)
    art, _ = run_load(tmp_path, params_for(smplx_folder), "sub1_box_013")
    np.testing.assert_array_equal(art["contact"], labels)
    assert art.attrs["provenance"]["contact"] == "labels in the file"


# --------------------------------------------------------------------------- the schema
def test_schema_is_exactly_the_intermimic_one(tmp_path, smplx_folder):
    smplx_folder.clip("sub1_box_014", standing(3), np.tile(STAND_TRANS, (3, 1)))
    a, ma = run_load(tmp_path, params_for(smplx_folder), "sub1_box_014")
    b, mb = run_load(tmp_path / "real", load.Params(), "sub3_largebox_003")
    assert a.array_names() == b.array_names()
    for k in a.array_names():
        assert a[k].dtype == b[k].dtype and a[k].shape[1:] == b[k].shape[1:], k
        assert set(a.array_attrs(k)) == set(b.array_attrs(k)), k
    assert set(a.attrs) == set(b.attrs)
    for k in ("schema", "joint_names", "joint_parents", "quat_convention", "frame", "synthetic"):
        assert a.attrs[k] == b.attrs[k], k
    assert a.attrs["source_format"] == "smplx_npz" and b.attrs["source_format"] == "intermimic_pt"
    ta, tb = a.table("frames"), b.table("frames")
    assert list(ta.columns) == list(tb.columns) and list(ta.dtypes) == list(tb.dtypes)
    assert set(ma) == set(mb)


# --------------------------------------------------------------------------- formats and planning
def test_auto_detection_by_extension(tmp_path, smplx_folder):
    smplx_folder.clip("sub1_box_015", standing(2), np.tile(STAND_TRANS, (2, 1)))
    shutil.copy(omomo_demo_dir() / "sub3_largebox_003.pt", smplx_folder.clips / "sub3_largebox_003.pt")
    fmt = lambda **kw: {u.name: u.meta.get("format") for u in load.units(params_for(smplx_folder, **kw), {})}
    assert fmt() == {"sub1_box_015": "smplx_npz", "sub3_largebox_003": "intermimic_pt"}  # sidecar .npz is no clip
    assert fmt(format="smplx_npz") == {"sub1_box_015": "smplx_npz"}
    assert fmt(format="intermimic_pt") == {"sub3_largebox_003": "intermimic_pt"}
    # the same clip id in both formats is ambiguous: both files fail, each naming the other
    smplx_folder.clip("sub3_largebox_003", standing(2), np.tile(STAND_TRANS, (2, 1)), sidecar=".object.npz")
    bad = [u for u in load.units(params_for(smplx_folder), {}) if u.error]
    assert len(bad) == 2 and {u.error.split(": ", 1)[0].rsplit(".", 1)[-1] for u in bad} == {"pt", "npz"}
    assert all("set load.format to pick one format" in u.error for u in bad)
    # both formats load from one folder
    run_load(tmp_path, params_for(smplx_folder, format="intermimic_pt"), "sub3_largebox_003")
    run_load(tmp_path, params_for(smplx_folder), "sub1_box_015")


def test_model_and_sidecar_digests_are_in_the_key(smplx_folder):
    smplx_folder.clip("sub1_box_016", standing(2), np.tile(STAND_TRANS, (2, 1)))
    k0 = load.units(params_for(smplx_folder), {})[0].key_extra
    assert all(k0[k] for k in ("sha256", "sidecar_sha256", "mesh_sha256", "model_sha256"))
    write_model(smplx_folder.models / "SMPLX_NEUTRAL.npz", seed=9)
    assert load.units(params_for(smplx_folder), {})[0].key_extra["model_sha256"] != k0["model_sha256"]


def test_model_file_is_never_unpickled(tmp_path, smplx_folder, capsys):
    write_model(smplx_folder.models / "SMPLX_NEUTRAL.npz", pickled_extra=True)
    smplx_folder.clip("sub1_box_017", standing(2), np.tile(STAND_TRANS, (2, 1)))
    run_load(tmp_path, params_for(smplx_folder), "sub1_box_017")
    assert "UNPICKLED" not in capsys.readouterr().out


def test_branch_and_bound_distances_equal_the_exhaustive_ones(smplx_folder):
    from models.geometry import ObjectSDF
    from models.geometry.union import union_sdf
    from models.objects import from_mesh
    from motion.contact import part_distances

    obj = from_mesh(smplx_folder.clips / "box.obj", "box", 1.0, sdf="mesh")
    sdf = ObjectSDF(obj)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-0.25, 0.25, (4, 120, 3))
    part = rng.integers(0, 10, 120)
    pose = (np.zeros((4, 3)), np.tile([1.0, 0, 0, 0], (4, 1)))
    args = (pts, part, 10, *pose, sdf.sdf, obj.bounds, 0.1)
    full = part_distances(*args)
    fast = part_distances(*args, lower_bound=lambda p: union_sdf(obj.primitives, p))
    near = full <= 0.1
    np.testing.assert_allclose(fast[near], full[near], atol=1e-12)
    assert ((fast > 0.1) == ~near).all()


def test_same_input_gives_a_bit_identical_artifact(tmp_path, smplx_folder):
    rng = np.random.default_rng(8)
    smplx_folder.clip("sub1_box_018", random_pose(rng, 5), rng.normal(0, 0.2, (5, 3)), fps=50.0,
                      track={"fps": 50.0, "position": np.tile([0.6, 0.0, 1.3], (5, 1))})
    a, ma = run_load(tmp_path / "a", params_for(smplx_folder), "sub1_box_018")
    b, mb = run_load(tmp_path / "b", params_for(smplx_folder), "sub1_box_018")
    assert ma == mb and a.attrs == b.attrs
    for k in a.array_names():
        assert a[k].tobytes() == b[k].tobytes(), k

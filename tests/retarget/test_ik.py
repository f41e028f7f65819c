"""The retargeting IK (retarget): table, solver, soft constraints, targets, metrics."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mink
import mujoco
import numpy as np
import pytest
import yaml

from models import objects, qp
from models.robot import names
from retarget import metrics as M
from retarget.balance import SupportConfig, support_rectangle
from retarget.collision import OBJECT, SELF, SoftCollision
from retarget.contacts import lead_in_blend, lead_in_runs, plan_palm_targets
from retarget.height_cap import PelvisCap
from retarget.model import ik_model, neutral_finger_qpos
from retarget.reach import scale_object_height, search_height_factor
from retarget.solver import FrameTargets, SolverConfig, WholeBodyIK
from retarget.stance import StanceConfig, detect_stance, hold_weights
from retarget.table import DEFAULT_TABLE, TableError, load_table, validate
from retarget.tasks import FrameRef, TaskStack
from retarget.validate import DegenerateMotion, check_motion
from spatial.transforms import mat_to_quat, quat_from_axis_angle
from stages.load import SKELETON


@pytest.fixture(scope="module")
def ikm():
    return ik_model("largebox")


def _far_object(ikm, q):
    q = q.copy()
    q[ikm.object_qpos: ikm.object_qpos + 7] = [3.0, 3.0, 0.2, 1, 0, 0, 0]
    return q


def _random_pose(ikm, seed: int, spread: float = 0.3):
    rng = np.random.default_rng(seed)
    m = ikm.model
    r = m.jnt_range[[m.joint(j).id for j in names.BODY_JOINTS]]
    q = _far_object(ikm, ikm.qpos0)
    q[ikm.body_qpos] = np.clip(q[ikm.body_qpos] + rng.uniform(-spread, spread, 29), r[:, 0] + 0.05, r[:, 1] - 0.05)
    q[:3] = [0.3, -0.2, 0.75]
    q[3:7] = quat_from_axis_angle([0.02, -0.03, 0.4])
    return q


def _fk_targets(ikm, q) -> FrameTargets:
    """Targets of every IK term taken from the robot's own forward kinematics at ``q``."""
    m = ikm.model
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)

    def pose(name, typ):
        if typ == "body":
            i = m.body(name).id
            return d.xpos[i].copy(), d.xquat[i].copy()
        i = m.site(name).id
        return d.site_xpos[i].copy(), mat_to_quat(d.site_xmat[i].reshape(3, 3))

    t = ikm.table
    rot = np.array([pose(f.robot, f.type)[1] for f in t.frames])
    rel = np.zeros((len(t.frames), 3))
    for i, f in enumerate(t.frames):
        if f.anchor is not None:
            a = t.frame(f.anchor)
            rel[i] = pose(f.robot, f.type)[0] - pose(a.robot, a.type)[0]
    return FrameTargets(rot=rot, rel=rel, root_xy=q[:2].copy(), stance=np.array([True, True]),
                        foot_pos=np.array([pose(f.sole, "site")[0] for f in t.feet]),
                        foot_quat=np.array([pose(f.link, "body")[1] for f in t.feet]))


# --------------------------------------------------------------------------- table
def test_table_names_only_existing_links_and_joints(ikm):
    names_h, _ = SKELETON()
    table = load_table(DEFAULT_TABLE)
    assert validate(table, ikm.model, names_h, names.BODY_JOINTS) == []
    # the documented link map
    m = {f.robot: f.human for f in table.frames}
    assert m["pelvis"] == "Pelvis" and m["torso_link"] == "Chest" and m["left_toe"] == "L_Toe"
    for side, s in (("left", "L"), ("right", "R")):
        assert m[f"{side}_hip_roll_link"] == f"{s}_Hip" and m[f"{side}_knee_link"] == f"{s}_Knee"
        assert m[f"{side}_shoulder_yaw_link"] == f"{s}_Shoulder" and m[f"{side}_elbow_link"] == f"{s}_Elbow"
        assert m[f"{side}_wrist_yaw_link"] == f"{s}_Wrist"
    assert table.sites["left_toe"] == ("left_ankle_roll_link", (0.10, 0.0, -0.02))
    # output order: the QP's joint columns are BODY_JOINTS, in order
    assert [ikm.model.joint(int(ikm.model.dof_jntid[d])).name for d in ikm.active_dofs[6:]] == list(names.BODY_JOINTS)


def test_table_errors_name_the_problem(ikm, tmp_path):
    raw = yaml.safe_load(DEFAULT_TABLE.read_text())
    raw["frames"][7]["robot"] = "left_tooe"  # a frame no other frame is anchored to
    raw["frames"][4]["human"] = "R_Knie"
    raw["tpose"]["left_elbw_joint"] = 0.3
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(raw))
    errs = validate(load_table(p), ikm.model, SKELETON()[0], names.BODY_JOINTS)
    text = "\n".join(errs)
    assert "left_tooe" in text and "R_Knie" in text and "left_elbw_joint" in text
    raw["frames"][5]["anchor"] = "nowhere"
    p.write_text(yaml.safe_dump(raw))
    load_table.cache_clear()
    with pytest.raises(TableError, match="nowhere"):
        load_table(p)


def test_neutral_fingers_are_open_and_in_range(ikm):
    q = neutral_finger_qpos()
    m = ikm.model
    r = m.jnt_range[[m.joint(j).id for j in names.HAND_JOINTS]]
    assert q.shape == (24,) and np.all(q >= r[:, 0] - 1e-9) and np.all(q <= r[:, 1] + 1e-9)
    np.testing.assert_allclose(ikm.qpos0[ikm.hand_qpos], q)


# --------------------------------------------------------------------------- solver
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ik_recovers_joints_from_fk_targets(ikm, seed):
    """Exact recovery of a random pose (some of which a robot could not stand in: the balance rows off)."""
    q_true = _random_pose(ikm, seed)
    tg = _fk_targets(ikm, q_true)
    ik = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False, posture_scale=0.0, balance=False))
    start = _far_object(ikm, ikm.qpos0)
    start[:2] = q_true[:2]
    ik.reset(start)
    r = ik.solve(tg, settle=True)
    assert r.ok
    err = np.abs(r.qpos[ikm.body_qpos] - q_true[ikm.body_qpos])
    assert err.max() < 1e-3, names.BODY_JOINTS[int(err.argmax())]
    assert np.abs(r.qpos[:3] - q_true[:3]).max() < 1e-4  # the pelvis height comes from the feet alone
    # the production posture pull biases a reachable pose only slightly
    ik2 = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False, balance=False))
    ik2.reset(start)
    assert np.abs(ik2.solve(tg, settle=True).qpos[ikm.body_qpos] - q_true[ikm.body_qpos]).max() < 5e-3


def test_unreachable_targets_stay_feasible_and_in_limits(ikm):
    """Palms 3 m away, feet stuck 30 cm under the floor, the box inside the torso: never infeasible."""
    ik = WholeBodyIK(ikm, 30.0)
    q0 = _far_object(ikm, ikm.qpos0)
    ik.reset(q0)
    tg = _fk_targets(ikm, q0)
    tg = replace(tg, contact=np.array([True, True]), palm_pos=np.array([[3.0, 2.0, 2.5], [-3.0, -2.0, 2.5]]),
                 foot_pos=tg.foot_pos - [0.0, 0.0, 0.3], root_xy=np.array([1.5, 0.0]))
    d = ik.configuration.data
    torso = d.xpos[ikm.model.body("torso_link").id].copy()
    m = ikm.model
    r = m.jnt_range[[m.joint(j).id for j in names.BODY_JOINTS]]
    slack = 0.0
    for t in range(40):
        ik.set_object_pose(np.concatenate([torso + [0.05, 0.0, 0.1], [1.0, 0, 0, 0]]))
        res = ik.solve(tg, settle=(t == 0))
        assert res.ok and res.failed_steps == 0
        qb = res.qpos[ikm.body_qpos]
        assert np.all(qb >= r[:, 0] - 1e-9) and np.all(qb <= r[:, 1] + 1e-9)
        slack = max(slack, res.slack_max)
    assert slack > 0.0  # the soft rows were violated and paid for, not made hard


def test_speed_limits_bound_each_frame(ikm):
    ik = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False))
    q0 = _far_object(ikm, ikm.qpos0)
    ik.reset(q0)
    ik.solve(_fk_targets(ikm, q0), settle=True)
    far = _fk_targets(ikm, _random_pose(ikm, 5, spread=1.0))
    prev = ik.qpos
    for _ in range(5):
        q = ik.solve(far).qpos
        dq = np.abs(q[ikm.body_qpos] - prev[ikm.body_qpos])
        assert np.all(dq <= ik.vmax[6:] / 30.0 + 1e-9)
        prev = q


def _straight_legs(ikm):
    """The home pose with straight legs, soles flat on the floor (pelvis 0.79 m up), object far away."""
    m = ikm.model
    q = _far_object(ikm, ikm.qpos0)
    for j in names.BODY_JOINTS:
        if any(k in j for k in ("hip_pitch", "knee", "ankle_pitch")):
            q[m.jnt_qposadr[m.joint(j).id]] = 0.0
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    q[2] -= min(d.site_xpos[m.site(f.sole).id][2] for f in ikm.table.feet)
    return q


CAP = 0.775


def test_pelvis_cap_comes_down_from_the_first_frame(tmp_path):
    """The first frame's height for ``delay_s``, then a smoothstep down to the cap over ``ramp_s``; the table's
    optional section gives it, the default table has none."""
    cap = PelvisCap(height_m=0.775, delay_s=0.3, ramp_s=1.0)
    t = np.array([0.0, 0.3, 0.55, 0.8, 1.3, 2.0])
    drop = 0.045 * np.array([0, 0, 0.15625, 0.5, 1, 1])  # u^2 (3 - 2u) at u = 0, 0, 0.25, 0.5, 1, 1
    assert np.allclose(cap.limits(0.82, t), 0.82 - drop)
    assert np.allclose(cap.limits(0.70, t), 0.775)  # a pelvis below the cap is never bounded below it
    raw = yaml.safe_load(DEFAULT_TABLE.read_text())
    raw["pelvis_cap"] = {"height_m": 0.775, "delay_s": 0.3, "ramp_s": 1.0}
    p = tmp_path / "capped.yaml"
    p.write_text(yaml.safe_dump(raw))
    load_table.cache_clear()
    try:
        assert load_table(p).pelvis_cap == cap and load_table(DEFAULT_TABLE).pelvis_cap is None
    finally:
        load_table.cache_clear()


def test_root_z_max_bounds_the_root_height(ikm):
    """Targets of a straight-legged stance (pelvis 0.79 m): with ``root_z_max`` every solved frame keeps the
    pelvis at or below it (a hard bound on the root's z step, equal to ``root_z_max - z``); the same solve
    without it goes up to the targets' height."""
    q_true = _straight_legs(ikm)
    assert q_true[2] > CAP + 0.01
    tg = _fk_targets(ikm, q_true)

    def solve(targets):
        ik = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False))
        start = q_true.copy()
        start[2] = 0.70
        ik.reset(start)
        ik.solve(targets, settle=True)
        heights = [ik.solve(targets).qpos[2] for _ in range(5)]
        return ik, np.array(heights)

    ik, z = solve(replace(tg, root_z_max=CAP))
    assert np.all(z <= CAP + 1e-9) and z[-1] > CAP - 0.005
    lb, ub = ik.joint_bounds()
    assert ub[2] == pytest.approx(CAP - ik.qpos[2], abs=1e-12) and np.isinf(lb[2])
    free, z_free = solve(tg)
    assert np.isinf(free.joint_bounds()[1][2])
    assert z_free[-1] == pytest.approx(q_true[2], abs=0.005)


def test_a_pelvis_above_its_bound_comes_down_within_the_step_limits(ikm):
    ik = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False))
    q = _straight_legs(ikm)
    q[2] += 0.05  # above the bound, and above what the targets ask
    ik.reset(q)
    tg = replace(_fk_targets(ikm, q), root_z_max=CAP)
    ik.solve(tg, settle=True)  # no speed limits on a settled first frame: straight to the bound
    assert ik.qpos[2] == pytest.approx(CAP, abs=1e-9)


@pytest.mark.parametrize("key, bad", [
    ("pelvis_cap", {"height_m": "high", "delay_s": 0.3, "ramp_s": 1.0}),
    ("pelvis_cap", {"height_m": -0.5, "delay_s": 0.3, "ramp_s": 1.0}),
    ("pelvis_cap", {"height_m": 0.775}), ("pelvis_cap", {"height_m": 0.775, "delay_s": 0.3, "ramp_s": 0.0}),
    ("balance", {"heel_x": 0.2, "toe_x": 0.1, "half_width": 0.03, "margin": 0.0}), ("balance", {"heel_x": "back"}),
])
def test_optional_table_sections_name_the_problem(tmp_path, key, bad):
    raw = yaml.safe_load(DEFAULT_TABLE.read_text())
    raw[key] = bad
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(raw))
    load_table.cache_clear()
    try:
        with pytest.raises(TableError, match=key):
            load_table(p)
    finally:
        load_table.cache_clear()


def test_support_rectangle_of_two_feet():
    cfg = SupportConfig(heel_x=-0.06, toe_x=0.135, half_width=0.032, margin=0.03)
    pos = np.array([[0.0, 0.1, 0.03], [0.1, -0.1, 0.03]])
    axes, lo, hi = support_rectangle(pos, np.zeros(2), cfg)
    np.testing.assert_allclose(axes, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(lo, [-0.06 + 0.03, -0.1 - 0.032 + 0.03], atol=1e-12)
    np.testing.assert_allclose(hi, [0.1 + 0.135 - 0.03, 0.1 + 0.032 - 0.03], atol=1e-12)
    # the same feet turned by 30 deg about a point: the same bounds along the turned axes, shifted
    a = np.deg2rad(30.0)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    pos2 = pos.copy()
    pos2[:, :2] = pos[:, :2] @ R.T + [1.0, 2.0]
    axes2, lo2, hi2 = support_rectangle(pos2, np.full(2, a), cfg)
    np.testing.assert_allclose(axes2, axes @ R.T, atol=1e-12)
    shift = axes2 @ [1.0, 2.0]
    np.testing.assert_allclose(lo2, lo + shift, atol=1e-12)
    np.testing.assert_allclose(hi2, hi + shift, atol=1e-12)
    # a margin wider than the rectangle leaves its middle
    axes3, lo3, hi3 = support_rectangle(pos, np.zeros(2), replace(cfg, margin=0.5))
    np.testing.assert_allclose(lo3, hi3)


def test_balance_rows_linearise_the_centre_of_mass(ikm):
    ik = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False))
    q = _random_pose(ikm, 7)
    ik.reset(q)
    d = ik.configuration.data
    sup = ik.support
    A, b = sup.rows(d, ik.act)
    axes, lo, hi = sup.bounds(d)
    c0 = axes @ sup.com(d)[:2]
    np.testing.assert_allclose(b, sup.cfg.gain * np.r_[hi - c0, c0 - lo], atol=1e-12)
    dq = np.random.default_rng(0).normal(scale=1e-4, size=ik.act.size)
    full = np.zeros(ikm.model.nv)
    full[ik.act] = dq
    q1 = d.qpos.copy()
    mujoco.mj_integratePos(ikm.model, q1, full, 1.0)
    ik.configuration.update(q1)
    c1 = axes @ sup.com(ik.configuration.data)[:2]  # the rectangle itself moved a little too: use the old axes
    np.testing.assert_allclose(A[:2] @ dq, c1 - c0, atol=1e-7)


def test_balance_keeps_the_centre_of_mass_over_the_feet(ikm):
    """Targets of a pose leaning back with the arms behind (its CoM behind the heels): with the balance
    rows every solved frame ends with the CoM inside the support rectangle; without them it stays out."""
    m = ikm.model
    q = _straight_legs(ikm)
    for j, v in (("waist_pitch_joint", -0.5), ("left_shoulder_pitch_joint", 1.5),
                 ("right_shoulder_pitch_joint", 1.5)):
        q[m.jnt_qposadr[m.joint(j).id]] = v
    tg = _fk_targets(ikm, q)
    support = WholeBodyIK(ikm, 30.0).support

    def outside(cfg):
        ik = WholeBodyIK(ikm, 30.0, cfg)
        ik.reset(q)
        ik.solve(tg, settle=True)
        for _ in range(5):
            ik.solve(tg)
        d = ik.configuration.data
        axes, lo, hi = support.bounds(d)
        c = axes @ support.com(d)[:2]
        return float(max(np.max(lo - c), np.max(c - hi)))

    assert outside(SolverConfig(collisions=False, balance=False)) > 0.01
    assert outside(SolverConfig(collisions=False)) <= 1e-3


def test_joint_bounds_match_mink_configuration_limit(ikm):
    ik = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False))
    ik.reset(_random_pose(ikm, 3))
    lim = ik.climit.compute_qp_inequalities(ik.configuration, ik.dt)
    lb, ub = qp.bounds_from_constraint(lim.G, lim.h, ik.act, ikm.model.nv)
    lb2, ub2 = ik.joint_bounds()
    np.testing.assert_allclose(lb[6:], lb2[6:], atol=1e-12)
    np.testing.assert_allclose(ub[6:], ub2[6:], atol=1e-12)


def test_task_stack_matches_mink_and_finite_differences(ikm):
    m = ikm.model
    cfg = mink.Configuration(m, _random_pose(ikm, 4))
    st = TaskStack(m)
    elbow = FrameRef.of(m, "left_elbow_link", "body")
    palm = FrameRef.of(m, "left_hand_palm_center", "site")
    i_rot = st.add_rotation(elbow)
    i_pt = st.add_point(palm, anchor=elbow)
    i_ax = st.add_axis(palm, (0.0, 0.0, 1.0))
    tq = quat_from_axis_angle([0.1, -0.2, 0.05])
    st.target[i_rot] = tq
    st.target[i_pt, :3] = [0.1, 0.2, -0.1]
    st.target[i_ax, :3] = [0.0, 0.0, -1.0]
    st.cost[:] = 1.0
    # rotation error has mink FrameTask's magnitude
    ft = mink.FrameTask("left_elbow_link", "body", position_cost=0.0, orientation_cost=1.0)
    ft.set_target(mink.SE3(wxyz_xyz=np.concatenate([tq, np.zeros(3)])))
    mink_err = np.linalg.norm(ft.compute_error(cfg)[3:])
    assert np.linalg.norm(st.error(i_rot, cfg.data)) == pytest.approx(mink_err, rel=1e-6)
    # Jacobians against finite differences of the errors
    W, e = st.residual(cfg.data)
    rng = np.random.default_rng(0)
    dq = np.zeros(m.nv)
    dq[ikm.active_dofs] = rng.normal(size=ikm.active_dofs.size) * 1e-6
    q2 = cfg.q.copy()
    mujoco.mj_integratePos(m, q2, dq, 1.0)
    cfg2 = mink.Configuration(m, q2)
    e2 = np.concatenate([st.error(i, cfg2.data) for i in range(3)])
    e1 = -e  # costs are 1
    np.testing.assert_allclose(e2 - e1, W @ dq, atol=2e-9)


def test_collision_rows_push_out_and_linearise(ikm):
    """A shin inside the box: its row's linear prediction matches the true distance change."""
    m = ikm.model
    col = SoftCollision(ikm)
    d = mujoco.MjData(m)
    q = ikm.qpos0.copy()
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    shin = d.geom_xpos[m.geom("left_shin_collision").id].copy()
    q[ikm.object_qpos: ikm.object_qpos + 7] = np.concatenate([shin + [0.2, 0.0, 0.0], [1.0, 0, 0, 0]])
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    rows = col.rows(d, ikm.active_dofs)
    g = m.geom("left_shin_collision").id
    k = [j for j, i in enumerate(rows.pair) if col.g1[i] == g and col.kind[i] == OBJECT]
    assert k, "the penetrating shin has a row"
    k = k[0]
    assert rows.dist[k] < 0 and rows.b[k] < 0  # violated: needs a slack or a push out
    dq = np.zeros(m.nv)
    dq[ikm.active_dofs] = -1e-4 * rows.A[k] / np.linalg.norm(rows.A[k])  # along the push-out direction
    q2 = q.copy()
    mujoco.mj_integratePos(m, q2, dq, 1.0)
    d.qpos[:] = q2
    mujoco.mj_kinematics(m, d)
    i = rows.pair[k]
    d_new = mujoco.mj_geomDistance(m, d, int(col.g1[i]), int(col.g2[i]), 0.1, np.zeros(6))
    predicted = -(rows.A[k] @ dq[ikm.active_dofs])
    assert d_new - rows.dist[k] == pytest.approx(predicted, rel=0.05)
    assert predicted > 0


def test_self_pairs_are_the_simulated_ones(ikm):
    col = SoftCollision(ikm)
    m = ikm.model
    pairs = {(m.geom(int(a)).name, m.geom(int(b)).name) for a, b, k in zip(col.g1, col.g2, col.kind) if k == SELF}
    assert {("left_thigh_collision", "left_wrist_collision"), ("left_wrist_collision", "left_thigh_collision")} & pairs
    assert not any(a.startswith("left_hand_") and b.startswith("left_hand_") for a, b in pairs)  # one hand's fingers
    assert not any({a, b} == {"left_thigh_collision", "left_shin_collision"} for a, b in pairs)  # parent-child bodies
    # hands do not collide with the G1 body in the simulation (models.physics), so not here either
    assert not any((a.startswith("left_hand_") and "wrist" in b) or (b.startswith("left_hand_") and "wrist" in a)
                   for a, b in pairs)


def test_qp_is_feasible_with_contradicting_rows():
    """Two rows that cannot both hold at dq = 0 ask for slack, never infeasibility."""
    H = np.eye(2)
    c = np.zeros(2)
    A = np.array([[1.0, 0.0], [-1.0, 0.0]])
    b = np.array([-0.1, -0.1])  # x <= -0.1 and x >= 0.1
    r = qp.solve(H, c, np.full(2, -1.0), np.full(2, 1.0), A, b, 1e4, 10.0)
    assert r.ok and r.slack.sum() == pytest.approx(0.2, abs=1e-3)


# --------------------------------------------------------------------------- targets
def test_stance_hysteresis():
    T = 40
    toe = np.zeros((T, 3))
    speed = np.r_[np.zeros(10), np.full(5, 0.015), np.zeros(10), np.full(10, 0.05), np.zeros(5)]
    toe[:, 0] = np.cumsum(speed)
    st = detect_stance(toe, StanceConfig())
    assert st[:10].all()
    assert st[10:15].all()  # 1.5 cm/frame: above the entry threshold but below the exit one
    assert st[15:25].all() and not st[25:35].any() and st[36:].all()
    # the same speeds starting in swing do not enter stance at 1.5 cm/frame
    toe2 = np.zeros((10, 3))
    toe2[:, 0] = np.cumsum(np.full(10, 0.015))
    assert not detect_stance(toe2).any()


def test_stance_hold_lets_go_before_lift_off():
    """Full hold through a stance run; over its last K frames ``s((stop - t) / (K + 1))``; a run that lasts to
    the clip's end keeps it; swing frames get 1."""
    st = np.zeros((20, 2), dtype=bool)
    st[2:12, 0] = True  # ends at frame 12
    st[2:4, 1] = True  # shorter than K
    st[15:, 1] = True  # lasts to the end
    w = hold_weights(st, 4)
    u = np.array([5, 4, 3, 2, 1]) / 5.0
    s = u * u * (3 - 2 * u)
    assert np.allclose(w[2:8, 0], 1.0) and np.allclose(w[8:12, 0], s[1:])
    assert np.allclose(w[2:4, 1], s[3:]) and np.allclose(w[15:, 1], 1.0)
    assert np.allclose(w[~st], 1.0)
    assert np.allclose(hold_weights(st, 0), 1.0)


def test_stance_hold_is_taken_up_after_touch_down():
    """Over the first N frames of a run that starts after frame 0: ``s((t - start + 1) / (N + 1))``; with a
    release as well, the smaller of the two; a run from frame 0 is held at once."""
    st = np.zeros((20, 2), dtype=bool)
    st[5:15, 0] = True
    st[:8, 1] = True  # from the clip's start
    st[12:15, 1] = True  # shorter than both ramps
    w = hold_weights(st, 2, 3)
    s = lambda u: u * u * (3 - 2 * u)
    assert np.allclose(w[5:8, 0], s(np.array([1, 2, 3]) / 4.0)) and np.allclose(w[8:13, 0], 1.0)
    assert np.allclose(w[13:15, 0], s(np.array([2, 1]) / 3.0))
    assert np.allclose(w[:6, 1], 1.0) and np.allclose(w[6:8, 1], s(np.array([2, 1]) / 3.0))
    on, off = s(np.array([1, 2, 3]) / 4.0), s(np.array([3, 2, 1]) / 3.0)
    assert np.allclose(w[12:15, 1], np.minimum(on, off))
    assert np.allclose(w[~st], 1.0)
    assert np.allclose(hold_weights(st, 2, 0), hold_weights(st, 2))


def test_velocity_term_pulls_towards_the_previous_frame(tmp_path):
    """With the table's ``regularization.velocity`` set (the default table: 0, off), from the third frame
    on a diagonal term ``w_velocity (q (-) q_prev)`` on the floating base and the legs (waist and arms: 0);
    the settled first frame and the second have none."""
    raw = yaml.safe_load(DEFAULT_TABLE.read_text())
    assert raw["regularization"]["velocity"] == 0.0
    raw["regularization"]["velocity"] = 2.0
    p = tmp_path / "damped.yaml"
    p.write_text(yaml.safe_dump(raw))
    load_table.cache_clear()
    try:
        ikm = ik_model("largebox", p)
    finally:
        load_table.cache_clear()
    q = _straight_legs(ikm)
    ik = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False))
    n_leg = len(names.LEG_JOINTS)
    assert np.allclose(ik.w_velocity[ik.act[:6]], 2.0) and np.allclose(ik.w_velocity[ikm.body_dofs[:n_leg]], 2.0)
    assert np.allclose(ik.w_velocity[ikm.body_dofs[n_leg:]], 0.0) and ikm.body_dofs.size > n_leg
    ik.reset(q)
    tg = _fk_targets(ikm, q)
    ik.solve(tg, settle=True)
    assert ik.q_hold is None
    ik.solve(tg)  # the second frame moves freely off the settled first
    assert ik.q_hold is None
    prev = ik.qpos.copy()
    ik.solve(tg)
    np.testing.assert_array_equal(ik.q_hold, prev)
    terms = ik._diagonal()
    e = np.zeros(ikm.model.nv)
    mujoco.mj_differentiatePos(ikm.model, e, 1.0, prev, ik.configuration.data.qpos)
    assert any(wt is ik.w_velocity and np.allclose(err, e) for wt, err in terms)


def test_foot_hold_scales_the_stance_height_and_orientation_weights(ikm):
    q = _straight_legs(ikm)
    ik = WholeBodyIK(ikm, 30.0, SolverConfig(collisions=False))
    ik.reset(q)
    tg = replace(_fk_targets(ikm, q), stance=np.array([True, True]), foot_hold=np.array([1.0, 0.25]))
    ik._set_pass(1, tg)
    wp, wr = ik._w_stance
    c = ik.stack.cost
    assert np.allclose(c[ik.foot_pos[0]], [wp, wp, wp]) and np.allclose(c[ik.foot_rot[0]], wr)
    assert np.allclose(c[ik.foot_pos[1]], [wp, wp, 0.25 * wp]) and np.allclose(c[ik.foot_rot[1]], 0.25 * wr)


def test_two_handed_grasp_takes_opposite_faces():
    obj = objects.get("smallbox")  # one box primitive, base-centre frame
    box = max(obj.primitives, key=lambda p: np.prod(p.size))
    c = np.asarray(box.pos)
    h = np.asarray(box.size)
    T = 20
    palm = np.zeros((T, 2, 3))
    # both palms near the top face but clearly left/right (+-y): a nearest-face rule puts both on top
    palm[:, 0] = c + [0.0, 0.8 * h[1], h[2] + 0.01]
    palm[:, 1] = c + [0.0, -0.8 * h[1], h[2] + 0.01]
    active = np.zeros((T, 2), dtype=bool)
    active[5:, 0] = True
    active[8:, 1] = True
    plan = plan_palm_targets(palm, active, obj, standoff=0.0, inset=0.0, approach=3)
    f_left, f_right = plan.face[10]
    assert f_left == (f_right ^ 1)  # opposite faces of one axis
    assert {f_left, f_right} == {2, 3}  # the y faces (axis 1): the pair nearest both palms
    # targets lie on the assigned faces
    u = (plan.pos[10] - c) @ np.asarray(box.rotation)
    assert abs(abs(u[0, 1]) - h[1]) < 1e-9 and abs(abs(u[1, 1]) - h[1]) < 1e-9
    # a single hand takes its nearest face; lead-in frames come before onset, not during contact
    single = plan_palm_targets(palm, np.c_[active[:, 0], np.zeros(T, dtype=bool)], obj, standoff=0.0, approach=3)
    assert single.face[10, 0] == 5  # +z: the top face
    assert single.target[2:5, 0].all() and not single.active[2:5, 0].any() and not single.target[:2, 0].any()


def test_lead_in_runs_end_at_each_contact_onset():
    obj = objects.get("smallbox")
    T = 30
    palm = np.zeros((T, 2, 3))
    palm[..., 2] = 0.5
    active = np.zeros((T, 2), dtype=bool)
    active[10:20, 0] = True
    active[3:, 1] = True  # the right hand's lead-in is cut at frame 0
    plan = plan_palm_targets(palm, active, obj, approach=4)
    assert lead_in_runs(plan) == [(0, 6, 10), (1, 0, 3)]


def test_lead_in_blend_starts_at_the_palm_and_reaches_the_plan():
    p0, d0 = np.array([0.0, 0.0, 0.5]), np.array([1.0, 0.0, 0.0])
    tgt, direction = np.array([0.2, 0.0, 0.1]), np.array([0.0, 0.0, -1.0])
    start, onset = 10, 14
    rows = [lead_in_blend(t, start, onset, p0, d0, tgt, direction) for t in range(start, onset)]
    # smoothstep weights of (t - start + 1) / (onset - start + 1): 0.104, 0.352, 0.648, 0.896
    x = np.arange(1, 5) / 5.0
    a = x * x * (3 - 2 * x)
    np.testing.assert_allclose([p for p, _ in rows], (1 - a)[:, None] * p0 + a[:, None] * tgt, atol=1e-12)
    # directions stay unit, turn monotonically from the palm's normal to the planned one
    dirs = np.array([d for _, d in rows])
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    assert np.all(np.diff(dirs @ direction) > 0)
    # the step into the first lead-in frame is a fraction of the whole way (no jump to the plan)
    assert np.linalg.norm(rows[0][0] - p0) < 0.15 * np.linalg.norm(tgt - p0)


def test_object_height_scaling_keeps_rest_and_motion():
    obj = objects.get("smallbox")
    T = 5
    pose = np.zeros((T, 7))
    pose[:, 3] = 1.0
    pose[:, 0] = np.arange(T) * 0.1
    pose[:, 2] = np.array([0.0, 0.2, 0.4, 0.6, 0.0]) + obj.rest_height
    out = scale_object_height(pose, 0.5, obj)
    np.testing.assert_allclose(out[:, 2] - obj.rest_height, 0.5 * (pose[:, 2] - obj.rest_height), atol=1e-12)
    np.testing.assert_allclose(out[:, [0, 1, 3, 4, 5, 6]], pose[:, [0, 1, 3, 4, 5, 6]])
    np.testing.assert_array_equal(scale_object_height(pose, 1.0, obj), pose)


def test_reach_search_finds_least_change_factor():
    score = lambda f: 1.0 if f <= 0.8 else 0.5
    r = search_height_factor(score, 0.9, min_factor=0.5, steps=6)
    assert r.restored and 0.78 < r.factor <= 0.8
    assert search_height_factor(lambda f: 0.95, 0.9).factor == 1.0
    r = search_height_factor(lambda f: 0.3 + 0.1 * (1 - f), 0.9, min_factor=0.5)
    assert not r.restored and r.factor == 0.5


def test_degenerate_motion_is_rejected_with_a_reason():
    names_h, parents = SKELETON()
    rng = np.random.default_rng(0)
    base = np.zeros((4, 52, 3))
    base[:] = rng.normal(size=(52, 3)) * 0.3
    check_motion(base, parents, names_h)
    bad = base.copy()
    bad[2, 17, 1] = np.nan
    with pytest.raises(DegenerateMotion, match="NaN/Inf.*frame 2, joint L_Wrist"):
        check_motion(bad, parents, names_h)
    bad = base.copy()
    bad[1, 16] = bad[1, 15]
    with pytest.raises(DegenerateMotion, match="zero-length bone L_Shoulder->L_Elbow at frame 1"):
        check_motion(bad, parents, names_h)
    bad = base.copy()
    bad[3:] += [2.0, 0.0, 0.0]
    with pytest.raises(DegenerateMotion, match="root teleports 2.00 m between frames 2 and 3"):
        check_motion(bad, parents, names_h)


# --------------------------------------------------------------------------- metrics
def test_metrics_on_hand_built_cases():
    T = 6
    sole = np.zeros((T, 2, 2))
    sole[:, 0, 0] = [0.0, 0.0, 0.02, 0.02, 0.025, 0.1]  # left steps: 2 cm at frame 2, 5 mm, 7.5 cm
    stance = np.zeros((T, 2), dtype=bool)
    stance[:5, 0] = True  # left in stance 0-4: transitions 0-1, 1-2, 2-3, 3-4 are held; 2 cm slip in 1-2
    stance[3:, 1] = True  # right in stance 3-5, never moves: transitions 3-4, 4-5
    # held frames: 1, 2, 3, 4, 5 -> 5; slid: frame 2 only (left 2 cm); frame 5 left not held
    assert M.foot_slide_frac(sole, stance) == pytest.approx(1 / 5)
    assert M.foot_slide_frac(sole, np.zeros((T, 2), dtype=bool)) == 0.0

    frac, worst = M.penetration_stats(np.array([0.0, 0.01, 0.021, 0.05, -0.3]))
    assert frac == pytest.approx(2 / 5) and worst == pytest.approx(0.05)

    q = np.array([[0.0, 1.0], [0.5, 2.1], [-0.2, 0.0]])
    assert M.joint_limit_violations(q, np.array([-0.1, 0.0]), np.array([1.0, 2.0])) == 2
    assert M.joint_vel_max(q, 30.0) == pytest.approx(2.1 * 30.0)

    hc = np.array([[1, 0], [1, 1], [0, 0], [0, 1]], dtype=bool)
    dist = np.array([[0.01, 0.5], [0.04, -0.01], [0.0, 0.0], [0.03, 0.031]])
    assert M.contact_preservation(hc, dist) == pytest.approx(2 / 4)
    assert M.contact_preservation(np.zeros((3, 2), dtype=bool), np.ones((3, 2))) == 1.0
    assert M.keypoint_err_mean(np.array([[0.1, np.nan], [0.3, 0.2]])) == pytest.approx(0.2)
    sole_z = np.array([[0.0, 0.012], [0.006, -0.004], [0.5, 0.5]])
    held = np.array([[1, 1], [1, 1], [0, 0]], dtype=bool)
    assert M.stance_grounded_frac(sole_z, held) == pytest.approx(2 / 4)  # pressed in counts as on the floor
    assert M.stance_grounded_frac(sole_z, held, tol=0.015) == 1.0
    assert M.stance_grounded_frac(sole_z, np.zeros((3, 2), dtype=bool)) == 1.0


def test_table_path_is_not_cwd_relative():
    assert DEFAULT_TABLE.is_absolute() and DEFAULT_TABLE.is_file()
    assert Path(load_table(DEFAULT_TABLE).path) == DEFAULT_TABLE

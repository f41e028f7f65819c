"""G1 + Inspire hands: sizes, orders, mass properties, drives, couplings, mirroring, sensors."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from models import assets, scene
from models.physics import CollisionBit, GeomRole, PhysicsConfig, apply_options, collision_bits
from models.robot import names
from models.robot.actuators import GainConfig, body_drives, joint_drive
from models.robot.g1 import SOLE_SPHERE_RADIUS, SOLE_SPHERES, SOLE_Z, RobotConfig
from models.robot.inspire_hand import ACTUATED_RANGES, COUPLINGS, HandConfig, couple
from spatial.transforms import quat_conj, quat_rotate


@pytest.fixture(scope="module")
def sc() -> scene.Scene:
    return scene.build(object="largebox")


def test_sizes(sc: scene.Scene) -> None:
    m = sc.model
    assert m.nq == 7 + 29 + 24 + 7
    assert m.nv == 6 + 29 + 24 + 6
    assert m.nu == 41 == names.NU
    assert m.neq == 12 + 1  # 12 finger couplings + the (inactive) torso anchor
    assert names.NQ_ROBOT == 60 and names.NV_ROBOT == 59


def test_rates_and_solver(sc: scene.Scene) -> None:
    o = sc.model.opt
    assert o.timestep == pytest.approx(0.005)
    assert o.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert o.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert (o.iterations, o.ls_iterations) == (10, 30)
    assert o.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    assert o.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and o.impratio == pytest.approx(10.0)
    assert sc.physics.substeps == 4 and sc.physics.control_dt == pytest.approx(0.02)
    assert o.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND  # PhysicsConfig.islands is off by default
    for i in range(sc.model.neq):
        if sc.model.eq_type[i] == mujoco.mjtEq.mjEQ_JOINT:
            assert sc.model.eq_solref[i, 0] >= 2 * o.timestep


def test_island_option_toggles_the_flag() -> None:
    spec = mujoco.MjSpec()
    island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    apply_options(spec, PhysicsConfig(islands=True))
    assert not spec.option.disableflags & island
    apply_options(spec, PhysicsConfig())
    assert spec.option.disableflags & island


def test_joint_and_actuator_order(sc: scene.Scene) -> None:
    m = sc.model
    joints = [m.joint(i).name for i in range(m.njnt)]
    assert joints[0] == names.FREE_JOINT
    assert tuple(joints[1 : 1 + len(names.ROBOT_JOINTS)]) == names.ROBOT_JOINTS
    assert joints[-1] == scene.OBJECT_JOINT
    # BODY_JOINTS is the order of the G1 MJCF itself
    raw = mujoco.MjSpec.from_file(str(assets.g1_mjcf())).compile()
    assert tuple(raw.joint(i).name for i in range(1, raw.njnt)) == names.BODY_JOINTS
    assert tuple(m.actuator(i).name for i in range(m.nu)) == names.ACTUATORS
    for i in range(m.nu):  # each actuator drives the joint of the same name
        assert m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        assert m.joint(int(m.actuator_trnid[i, 0])).name == names.ACTUATORS[i]
    for j, q in zip(names.BODY_JOINTS, names.BODY_QPOS_INDEX):
        assert m.jnt_qposadr[m.joint(j).id] == q
    for j, q in zip(names.HAND_JOINTS, names.HAND_QPOS_INDEX):
        assert m.jnt_qposadr[m.joint(j).id] == q
    for n in names.TRACKED_LINKS + names.HAND_CONTACT_LINKS:
        m.body(n)
    for n in names.FINGERTIP_SITES + names.PALM_SITES:
        m.site(n)


def test_rubber_hand_removed_and_wrist_corrected(sc: scene.Scene) -> None:
    m = sc.model
    geom_names = [m.geom(i).name for i in range(m.ngeom)]
    assert not any(n.endswith("_hand_collision") and not n.startswith(("left_hand_", "right_hand_"))
                   for n in geom_names)
    mesh_names = [m.mesh(i).name for i in range(m.nmesh)]
    assert not any("rubber_hand" in n for n in mesh_names)
    for side, sy in (("left", 1.0), ("right", -1.0)):
        b = m.body(f"{side}_wrist_yaw_link").id
        # Unitree's bare wrist_yaw_link (g1_29dof_rev_1_0.urdf): 0.08457647 kg, CoM (0.0220, +-0.000495, 0.000539)
        assert m.body_mass[b] == pytest.approx(0.254576 - 0.170, abs=1e-9)
        np.testing.assert_allclose(m.body_ipos[b], [0.02200381568, sy * 0.00049485096, 0.00053861123], atol=2e-6)
        assert np.all(m.body_inertia[b] > 0)
        assert m.body_inertia[b].max() < 1e-4  # the rubber hand's 2.8e-4 kg m^2 is gone


def test_hand_masses(sc: scene.Scene) -> None:
    m = sc.model
    for side in names.SIDES:
        mass = m.body_subtreemass[m.body(names.hand_name(side, "palm")).id]
        assert mass == pytest.approx(0.50, abs=0.02)


def test_body_drives_follow_rotor_inertia(sc: scene.Scene) -> None:
    m = sc.model
    gains = GainConfig()
    omega = 2 * math.pi * 10.0
    # a leg joint: the plain mjlab rule on a 7520-22 motor
    knee = joint_drive("left_knee_joint", gains)
    arm_7520_22 = 0.489e-4 * (4.5 * 5) ** 2 + 0.109e-4 * 5**2 + 0.738e-4
    assert knee.armature == pytest.approx(arm_7520_22)
    assert knee.kp == pytest.approx(arm_7520_22 * omega**2)
    assert knee.kd == pytest.approx(2 * 2.0 * arm_7520_22 * omega)
    assert knee.effort == 139.0
    for i, d in enumerate(body_drives(gains)):
        a = m.actuator(d.joint).id
        assert a == i
        assert m.actuator_gainprm[a, 0] == pytest.approx(d.kp)
        assert m.actuator_biasprm[a, 1] == pytest.approx(-d.kp)
        assert m.actuator_biasprm[a, 2] == pytest.approx(-d.kd)
        assert m.actuator_forcerange[a, 1] == pytest.approx(d.effort)
        assert m.dof_armature[m.jnt_dofadr[m.joint(d.joint).id]] == pytest.approx(d.armature)
    hc = HandConfig()
    for j in names.HAND_ACTUATED:
        a = m.actuator(j).id
        assert m.actuator_gainprm[a, 0] == pytest.approx(hc.kp)
    for j in names.HAND_JOINTS:
        assert m.dof_armature[m.jnt_dofadr[m.joint(j).id]] == pytest.approx(hc.armature)


def test_collision_filter_matrix() -> None:
    def collide(a: GeomRole, b: GeomRole) -> bool:
        (ta, ca), (tb, cb) = collision_bits(a), collision_bits(b)
        return bool(ta & cb or tb & ca)

    R = GeomRole
    assert collide(R.HAND, R.OBJECT) and collide(R.HAND, R.HAND) and collide(R.HAND, R.STATIC)
    assert collide(R.BODY, R.OBJECT) and collide(R.BODY, R.STATIC) and collide(R.BODY, R.BODY)
    assert collide(R.FOOT, R.STATIC) and collide(R.OBJECT, R.STATIC) and collide(R.OBJECT, R.OBJECT)
    assert not collide(R.HAND, R.BODY) and not collide(R.HAND, R.FOOT)
    assert not collide(R.STATIC, R.STATIC)
    assert all(not collide(R.VISUAL, r) for r in R)
    assert CollisionBit.HAND not in CollisionBit(collision_bits(R.BODY)[1])


def test_collision_bits_in_model(sc: scene.Scene) -> None:
    m = sc.model
    for i in range(m.ngeom):
        name = m.geom(i).name
        ct, ca = int(m.geom_contype[i]), int(m.geom_conaffinity[i])
        if name.startswith(("left_hand_", "right_hand_")) and name.endswith("_collision"):
            assert (ct, ca) == collision_bits(GeomRole.HAND)
        elif name.startswith("object_col"):
            assert (ct, ca) == collision_bits(GeomRole.OBJECT)
        elif name.endswith("_collision"):
            assert ct == CollisionBit.BODY
    # nothing touches at the home pose except feet on the floor and the object on the table
    d = sc.make_data()
    for c in d.contact[: d.ncon]:
        pair = {m.geom(c.geom1).name, m.geom(c.geom2).name}
        assert pair & {"floor", "table_top"}, pair


def _hold_home(sc: scene.Scene) -> mujoco.MjData:
    d = sc.make_data()
    scene.set_anchor(sc.model, d, True)
    return d


def test_couplings_hold_while_closing(sc: scene.Scene) -> None:
    m = sc.model
    d = _hold_home(sc)
    hi = np.array([r[1] for r in ACTUATED_RANGES] * 2)
    adr = {j: m.jnt_qposadr[m.joint(j).id] for j in names.HAND_JOINTS}
    hand_act = [m.actuator(j).id for j in names.HAND_ACTUATED]
    worst = 0.0
    steps = int(1.0 / m.opt.timestep)
    for k in range(steps + 60):
        frac = min(1.0, k / steps)
        d.ctrl[hand_act] = frac * hi
        mujoco.mj_step(m, d)
        for side in names.SIDES:
            for c in COUPLINGS:
                q_child = d.qpos[adr[names.hand_name(side, c.child)]]
                q_parent = d.qpos[adr[names.hand_name(side, c.parent)]]
                worst = max(worst, abs(q_child - (c.offset + c.mult * q_parent)))
    assert worst < 0.05
    # the fingers closed (the index stops on the opposed thumb, which loads the couplings)
    for side in names.SIDES:
        assert d.qpos[adr[names.hand_name(side, "middle_proximal_joint")]] > 1.4
        assert d.qpos[adr[names.hand_name(side, "index_proximal_joint")]] > 0.8


def test_hands_mirror(sc: scene.Scene) -> None:
    m = sc.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    lo = np.array([r[0] for r in ACTUATED_RANGES])
    hi = np.array([r[1] for r in ACTUATED_RANGES])
    sites = names.HAND_LOCAL_FINGERTIPS + (names.HAND_LOCAL_PALM_SITE,)
    for _ in range(5):
        a = rng.uniform(lo, hi)
        d.qpos[:] = m.qpos0
        for j, v in zip(names.HAND_JOINTS, couple(np.concatenate([a, a]))):
            d.qpos[m.jnt_qposadr[m.joint(j).id]] = v
        mujoco.mj_kinematics(m, d)
        local = {}
        for side in names.SIDES:
            w = m.body(f"{side}_wrist_yaw_link").id
            qinv = quat_conj(d.xquat[w])
            local[side] = np.array(
                [quat_rotate(qinv, d.site_xpos[m.site(names.hand_name(side, s)).id] - d.xpos[w]) for s in sites]
            )
        # the left hand is the right hand reflected through the wrist's x-z plane
        np.testing.assert_allclose(local["left"], local["right"] * np.array([1.0, -1.0, 1.0]), atol=1e-5)
    # palm site axes: z = palm normal, x = fingers, for both hands (wrist frame)
    for side, ny in (("left", -1.0), ("right", 1.0)):
        w = m.body(f"{side}_wrist_yaw_link").id
        r_w = d.xmat[w].reshape(3, 3)
        r_s = d.site_xmat[m.site(names.hand_name(side, names.HAND_LOCAL_PALM_SITE)).id].reshape(3, 3)
        np.testing.assert_allclose(r_w.T @ r_s[:, 2], [0.0, ny, 0.0], atol=1e-6)
        np.testing.assert_allclose(r_w.T @ r_s[:, 0], [1.0, 0.0, 0.0], atol=1e-6)


def test_hand_mount(sc: scene.Scene) -> None:
    m = sc.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    for side in names.SIDES:
        w = m.body(f"{side}_wrist_yaw_link").id
        p = m.body(names.hand_name(side, "palm")).id
        rel = quat_rotate(quat_conj(d.xquat[w]), d.xpos[p] - d.xpos[w])
        np.testing.assert_allclose(rel, [0.0415, 0.0, 0.0], atol=1e-9)


def test_contact_sensors_read_hand_forces(sc: scene.Scene) -> None:
    m = sc.model
    assert tuple(sc.contact_slices)[-len(names.CONTACT_SENSORS) :] == names.CONTACT_SENSORS
    for s in names.CONTACT_SENSORS:
        assert m.sensor(s).type == mujoco.mjtSensor.mjSENS_CONTACT
        assert m.sensor_dim[m.sensor(s).id] == 4
    # press the object onto the left palm: the palm's sensor sees it, the others do not
    d = _hold_home(sc)
    site = d.site_xpos[m.site(names.PALM_SITES[0]).id]
    normal = d.site_xmat[m.site(names.PALM_SITES[0]).id].reshape(3, 3)[:, 2]
    a = sc.object_qpos_adr
    half = 0.1688  # largebox half size along its second axis, about what the palm touches
    d.qpos[a : a + 3] = site + normal * (half - 0.002)
    d.qpos[a + 3 : a + 7] = [1, 0, 0, 0]
    mujoco.mj_forward(m, d)
    f = sc.contact_forces(d)
    palm = names.HAND_CONTACT_LINKS.index(names.HAND_PALM_LINKS[0])
    assert f[palm, 0] >= 1 and np.linalg.norm(f[palm, 1:]) > 0
    right = [i for i, n in enumerate(names.HAND_CONTACT_LINKS) if n.startswith("right")]
    assert np.all(f[right, 0] == 0)


def test_write_scene(tmp_path) -> None:
    out = scene.write_scene("largebox", tmp_path / "scene.xml")
    m = mujoco.MjModel.from_xml_path(str(out))
    assert (m.nq, m.nu) == (67, 41)
    assert m.nkey == 1


# ---- the lean contact model, the legacy model and the planning model ----------------------------


@pytest.fixture(scope="module")
def legacy() -> scene.Scene:
    return scene.build(robot=RobotConfig.legacy(), object="largebox")


def _sole_geoms(m: mujoco.MjModel, side: str) -> list[int]:
    bid = m.body(f"{side}_ankle_roll_link").id
    return [g for g in range(m.ngeom) if m.geom_bodyid[g] == bid and m.geom_contype[g]]


def test_soles_are_four_spheres_at_the_capsules_height(sc: scene.Scene, legacy: scene.Scene) -> None:
    m, lm = sc.model, legacy.model
    for side in names.SIDES:
        new, old = _sole_geoms(m, side), _sole_geoms(lm, side)
        assert len(new) == 4 and len(old) == 7
        assert all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE for g in new)
        assert all(lm.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE for g in old)
        np.testing.assert_allclose(m.geom_pos[new][:, :2], SOLE_SPHERES, atol=1e-12)
        # the sole's bottom (link frame) is where the MJCF capsules' is: centre z minus radius
        bottom_new = m.geom_pos[new][:, 2] - m.geom_size[new][:, 0]
        bottom_old = lm.geom_pos[old][:, 2] - lm.geom_size[old][:, 0]
        np.testing.assert_allclose(bottom_new, bottom_old.min(), atol=1e-9)
        assert SOLE_Z - SOLE_SPHERE_RADIUS == pytest.approx(bottom_old.min())
        # the spheres span the capsules' contact area (axis endpoints): within it, at least 90 % of its length
        ends = []
        for g in old:
            half = lm.geom_size[g, 1] * quat_rotate(lm.geom_quat[g], np.array([0.0, 0.0, 1.0]))
            ends += [lm.geom_pos[g] - half, lm.geom_pos[g] + half]
        ends = np.array(ends)
        xs, ys = np.array(SOLE_SPHERES)[:, 0], np.array(SOLE_SPHERES)[:, 1]
        assert ends[:, 0].min() <= xs.min() and xs.max() <= ends[:, 0].max()
        assert ends[:, 1].min() <= ys.min() and ys.max() <= ends[:, 1].max()
        assert np.ptp(xs) >= 0.9 * np.ptp(ends[:, 0])
        # no mass: the link's inertial is the MJCF's
        assert m.body_mass[m.body(f"{side}_ankle_roll_link").id] == lm.body_mass[lm.body(f"{side}_ankle_roll_link").id]


def test_standing_contacts_four_per_sole(sc: scene.Scene, legacy: scene.Scene) -> None:
    """At the home keyframe each flat sole touches the floor at 4 points (the capsules: 14)."""
    for s, per_foot in ((sc, 4), (legacy, 14)):
        m = s.model
        d = s.make_data()
        floor = m.geom("floor").id
        for side in names.SIDES:
            soles = set(_sole_geoms(m, side))
            n = sum(1 for c in d.contact[: d.ncon] if {c.geom1, c.geom2} & soles and floor in (c.geom1, c.geom2))
            assert n == per_foot, (side, n)


def test_legacy_config_is_the_old_model(sc: scene.Scene, legacy: scene.Scene) -> None:
    lo, o = legacy.model.opt, sc.model.opt
    assert lo.ls_iterations == 50 and lo.jacobian == mujoco.mjtJacobian.mjJAC_AUTO
    assert (lo.iterations, lo.cone, lo.impratio, lo.tolerance) == (o.iterations, o.cone, o.impratio, o.tolerance)
    imu = {"imu_ang_vel", "imu_lin_vel", "imu_lin_acc", "imu_upvector", "root_angmom"}
    lnames = {legacy.model.sensor(i).name for i in range(legacy.model.nsensor)}
    names_new = {sc.model.sensor(i).name for i in range(sc.model.nsensor)}
    assert imu <= lnames and not imu & names_new
    assert names_new == lnames - imu  # the contact sensors are the same
    # everything else is the same body: masses, dofs, actuators
    np.testing.assert_allclose(sc.model.body_subtreemass, legacy.model.body_subtreemass)
    assert (sc.model.nq, sc.model.nv, sc.model.nu) == (legacy.model.nq, legacy.model.nv, legacy.model.nu)


def test_render_free_scene_has_the_same_physics(sc: scene.Scene) -> None:
    lean = scene.build(object="largebox", visual=False)
    m, lm = sc.model, lean.model
    assert lm.nmesh == 0 and lm.ngeom < m.ngeom
    np.testing.assert_allclose(lm.body_mass, m.body_mass)
    np.testing.assert_allclose(lm.body_inertia, m.body_inertia)
    d, ld = sc.make_data(), lean.make_data()
    for _ in range(20):
        mujoco.mj_step(m, d)
        mujoco.mj_step(lm, ld)
    np.testing.assert_array_equal(d.qpos, ld.qpos)


def test_planning_model_welds_the_fingers() -> None:
    pose = np.array([lo + 0.4 * (hi - lo) for lo, hi in ACTUATED_RANGES] * 2)
    plan = scene.build(robot=RobotConfig.planning(pose), object="largebox", visual=False)
    full = scene.build(object="largebox", visual=False)
    pm, fm = plan.model, full.model
    assert (pm.nq, pm.nv, pm.nu) == (7 + 29 + 7, 6 + 29 + 6, 29)
    assert tuple(pm.actuator(i).name for i in range(pm.nu)) == names.BODY_JOINTS
    assert tuple(pm.joint(i).name for i in range(1, 30)) == names.BODY_JOINTS
    assert pm.neq == 1 and pm.nsensor == 0  # the torso anchor only; no hand contact sensors
    assert pm.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    for side in names.SIDES:
        palm = pm.body(names.hand_name(side, "palm")).id
        full_palm = fm.body(names.hand_name(side, "palm")).id
        assert pm.body_subtreemass[palm] == pytest.approx(fm.body_subtreemass[full_palm])
    # kinematics: the planning model at body joints q equals the full model at q with the fingers at the pose
    pd, fd = plan.make_data(), full.make_data()
    q36 = np.r_[fd.qpos[:7], fd.qpos[list(names.BODY_QPOS_INDEX)]]
    pd.qpos[:36] = q36
    fd.qpos[list(names.HAND_QPOS_INDEX)] = couple(pose)
    mujoco.mj_kinematics(pm, pd)
    mujoco.mj_kinematics(fm, fd)
    mujoco.mj_comPos(pm, pd)
    mujoco.mj_comPos(fm, fd)
    for s in names.FINGERTIP_SITES + names.PALM_SITES:
        np.testing.assert_allclose(pd.site_xpos[pm.site(s).id], fd.site_xpos[fm.site(s).id], atol=1e-9)
    for side in names.SIDES:  # the welded hand's centre of mass is the jointed hand's at that pose
        palm = names.hand_name(side, "palm")
        np.testing.assert_allclose(pd.subtree_com[pm.body(palm).id], fd.subtree_com[fm.body(palm).id], atol=1e-9)


@pytest.mark.parametrize(("push", "bound_cm"), [(0.0, 0.5), (0.3, 2.0)])
def test_planning_model_follows_the_full_model(push: float, bound_cm: float) -> None:
    """10 ms steps with welded fingers against 5 ms with jointed ones: 0.8 s from the home pose under PD,
    the pelvis given ``push`` m/s forward at the start; the pelvis paths stay within ``bound_cm``."""
    full = scene.build(object="largebox", table=False, visual=False)
    fm, fd = full.model, full.make_data()
    plan = scene.build(robot=RobotConfig.planning(fd.qpos[list(names.HAND_ACTUATED_QPOS_INDEX)]),
                       object="largebox", table=False, visual=False)
    pm, pd = plan.model, plan.make_data()
    assert (pm.opt.timestep, fm.opt.timestep) == (0.01, 0.005)
    assert PhysicsConfig.planning().control_dt == PhysicsConfig().control_dt
    pd.qpos[:] = np.r_[fd.qpos[:7], fd.qpos[list(names.BODY_QPOS_INDEX)], fd.qpos[-7:]]
    fd.qvel[0] = pd.qvel[0] = push
    worst = 0.0
    for _ in range(40):
        mujoco.mj_step(fm, fd, PhysicsConfig().substeps)
        mujoco.mj_step(pm, pd, PhysicsConfig.planning().substeps)
        worst = max(worst, float(np.linalg.norm(fd.qpos[:3] - pd.qpos[:3])))
    assert worst * 100 < bound_cm


def test_planning_model_keyframe_and_bad_input() -> None:
    plan = scene.build(robot=RobotConfig.planning(), object="largebox", table=False)
    d = plan.make_data()
    assert d.qpos.shape == (43,) and d.ctrl.shape == (29,)
    np.testing.assert_allclose(d.ctrl, d.qpos[7:36])
    with pytest.raises(ValueError, match="finger_pose"):
        RobotConfig.planning(np.zeros(11))
    with pytest.raises(ValueError, match="finger_pose"):
        RobotConfig.planning(np.full(12, 2.0))
    with pytest.raises(ValueError, match="feet"):
        RobotConfig(feet="boxes")  # type: ignore[arg-type]
    from env.model import env_model

    with pytest.raises(ValueError, match="planning model"):
        env_model("largebox", RobotConfig.planning())

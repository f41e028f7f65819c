"""The feasible planner's pieces: bit-exact rollouts, feed-forward torques, cost terms, determinism, judging."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from annotate.standing import standing_reference
from env.context import ANKLES
from env.references import ReferenceBank
from feasible.cost import CostContext, failure, grip, hand_object, planted_feet, root_position
from feasible.feedforward import FEET, FeedforwardConfig, feedforward_targets, stance_feet
from feasible.planner import Planner, PlannerConfig, initial_state
from feasible.rollouts import Rollouts, SensorView, planning_model
from feasible.squeeze import SqueezeConfig, squeeze_offsets
from feasible.target import PlanTarget
from models import objects
from models.geometry.sdf import object_sdf
from models.robot import names
from spatial.transforms import quat_conj, quat_rotate

UNIT = "stand_smallbox"


@pytest.fixture(scope="module")
def target() -> PlanTarget:
    bank = ReferenceBank.from_references({UNIT: standing_reference("smallbox", seconds=1.0)})
    return PlanTarget.from_bank(bank, 0)


@pytest.fixture(scope="module")
def pm():
    return planning_model("smallbox")


def test_rollouts_predict_sequential_execution_bit_for_bit(pm, target):
    d = initial_state(pm, target, target.joint_pos[0])
    rng = np.random.default_rng(0)
    ctrl = np.asarray(target.joint_pos[1:9][None] + 0.05 * rng.standard_normal((3, 8, 41)), np.float32).astype(float)
    ro = Rollouts(pm, threads=2)
    view = ro.run(pm.state(d), d.qacc_warmstart.copy(), ctrl)
    ro.close()
    seq = []
    for u in ctrl[2]:
        d.ctrl[:] = u
        mujoco.mj_step(pm.model, d, 4)
        seq.append(d.qpos.copy())
    np.testing.assert_array_equal(view.qpos[2], np.asarray(seq))
    # one thread or two, the same numbers
    d = initial_state(pm, target, target.joint_pos[0])
    ro1 = Rollouts(pm, threads=1)
    one = ro1.run(pm.state(d), d.qacc_warmstart.copy(), ctrl)
    np.testing.assert_array_equal(one.qpos, view.qpos)
    np.testing.assert_array_equal(one.link_pos, view.link_pos)


def test_cost_sensors_are_the_link_frames(pm, target):
    """Sensors are computed at the start of each physics step: the last substep's readings are the link
    frames after three of a control step's four substeps (5 ms before its end)."""
    d = initial_state(pm, target, target.joint_pos[0])
    ro = Rollouts(pm, threads=1)
    view = ro.run(pm.state(d), d.qacc_warmstart.copy(), target.joint_pos[1:3][None])
    d.ctrl[:] = target.joint_pos[1]
    mujoco.mj_step(pm.model, d, 3)
    mujoco.mj_kinematics(pm.model, d)
    np.testing.assert_allclose(view.link_pos[0, 0], d.xpos[pm.index.link_body], atol=1e-12)
    np.testing.assert_allclose(view.pelvis_quat[0, 0], d.xquat[pm.model.body(names.ROOT_LINK).id], atol=1e-12)


def test_feedforward_removes_the_standing_sag(pm, target):
    """Held at the reference's own angles the knees sag; with the feed-forward targets the static torque
    balance holds: kp (u - q) equals the inverse-dynamics torque of every loaded leg joint."""
    from env.model import EnvModel

    em = EnvModel(pm.object_name, pm.model, pm.index)
    ff = feedforward_targets(em, target, FeedforwardConfig(gravity_only=True))
    kp = pm.index.kp
    knee = names.ACTUATORS.index("left_knee_joint")
    torque = kp * (ff.targets - target.joint_pos)
    assert abs(ff.torque[0, knee]) > 5.0  # the knee carries weight
    np.testing.assert_allclose(torque[0, :12], np.clip(ff.torque[0, :12], -139, 139), rtol=1e-6, atol=1e-6)
    assert ff.stance.all() and ff.residual.max() < 1.0  # both feet carry the standing robot
    # in the simulation the pelvis holds its height within 1 cm over 1 s (it sags ~5 cm without)
    d = initial_state(pm, target, ff.targets[0])
    for t in range(1, target.frames):
        d.ctrl[:] = ff.targets[t]
        mujoco.mj_step(pm.model, d, 4)
    assert abs(d.qpos[2] - target.root_pos[-1, 2]) < 0.01


def test_stance_feet_are_the_low_slow_feet_or_else_the_lower_one(target):
    """A foot carries the body when its ankle frame is below ``stance_height_m`` and slower than
    ``stance_speed_m_s``; where neither foot is, only the lower one does (never a swinging foot)."""

    n = target.frames
    lp = target.link_pos.copy()
    il, ir = (names.TRACKED_LINKS.index(f) for f in FEET)
    z = np.zeros((n, 2))
    z[:] = 0.040                                    # both standing, 5 mm up: stance (1 cm of slack)
    z[10:20, 1] = 0.10                              # right foot lifted: left alone
    z[20:30] = [0.050, 0.070]                       # both above the slack: the lower (left) one
    z[30:40] = [0.039, 0.039]                       # both low again
    lp[:, il, 2], lp[:, ir, 2] = z[:, 0], z[:, 1]
    lp[:, [il, ir], :2] = 0.0
    lp[40:, ir, 0] = 0.02 * np.arange(n - 40)       # right foot sliding at 1 m/s: not in stance
    st = stance_feet(dataclasses.replace(target, link_pos=lp), FeedforwardConfig())
    cfg = FeedforwardConfig()
    assert cfg.stance_height_m == pytest.approx(0.045)
    np.testing.assert_array_equal(st[2:9], True)
    np.testing.assert_array_equal(st[12:19], [[True, False]] * 7)
    np.testing.assert_array_equal(st[22:29], [[True, False]] * 7)
    np.testing.assert_array_equal(st[32:39], True)
    np.testing.assert_array_equal(st[42:], [[True, False]] * (n - 42))


def _view(q: np.ndarray, n_links: int) -> SensorView:
    b, n = q.shape[:2]
    return SensorView(qpos=q, qvel=np.zeros((b, n, 10)), link_pos=np.zeros((b, n, n_links, 3)),
                      pelvis_quat=q[..., 3:7], com=np.zeros((b, n, 3)), sensordata=np.zeros((b, n, 200)))


def test_cost_terms_against_hand_computation(target):
    n, nq = 3, 67
    q = np.zeros((2, n, nq))
    q[..., 3] = 1.0
    q[..., 63] = 1.0  # object quaternion w (object_qpos 60)
    q[1, :, 0] = [0.1, 0.2, 0.3]  # the second rollout drifts in x
    links = np.zeros((n, len(names.TRACKED_LINKS), 3))
    ctx = CostContext(view=_view(q, len(names.TRACKED_LINKS)), root_pos=np.zeros((n, 3)),
                      root_quat=np.tile([1.0, 0, 0, 0], (n, 1)), link_pos=links, joint_pos=np.zeros((n, 41)),
                      com=np.zeros((n, 3)), object_pos=np.zeros((n, 3)), object_quat=np.tile([1.0, 0, 0, 0], (n, 1)),
                      hand_expected=np.zeros((n, 2), bool), act_qpos=np.arange(7, 48), object_qpos=60,
                      contact_adr=0)
    np.testing.assert_allclose(root_position(ctx), [[0, 0, 0], [0.01, 0.04, 0.09]])
    # pelvis 0.3 m off (> 0.25): failed from that step on
    np.testing.assert_array_equal(failure(ctx), [[0, 0, 0], [0, 0, 1]])


def test_hand_object_term_is_the_wrist_error_in_the_object_frame():
    """Two rollouts, one step: the object turned 90 deg about z and moved; in rollout 0 the wrists moved
    with it (no error), in rollout 1 the left wrist stayed where the reference had it."""
    from env.context import WRISTS
    from spatial.transforms import quat_from_axis_angle

    nl = len(names.TRACKED_LINKS)
    ref_links = np.zeros((1, nl, 3))
    ref_links[0, list(WRISTS)] = [[0.3, 0.2, 0.9], [0.3, -0.2, 0.9]]
    ref_obj, ref_q = np.array([[0.4, 0.0, 0.8]]), np.array([[1.0, 0, 0, 0]])
    turn = quat_from_axis_angle([0.0, 0.0, np.pi / 2])
    obj = np.array([1.0, 0.5, 0.85])
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # the same turn as a matrix
    moved = obj + (ref_links[0, list(WRISTS)] - ref_obj[0]) @ R.T
    q = np.zeros((2, 1, 67))
    q[..., 3] = 1.0
    q[..., 60:63] = obj
    q[..., 63:67] = turn
    view = _view(q, nl)
    view.link_pos[0, 0, list(WRISTS)] = moved
    view.link_pos[1, 0, list(WRISTS)] = [ref_links[0, WRISTS[0]], moved[1]]
    ctx = CostContext(view=view, root_pos=np.zeros((1, 3)), root_quat=np.array([[1.0, 0, 0, 0]]),
                      link_pos=ref_links, joint_pos=np.zeros((1, 41)), com=np.zeros((1, 3)), object_pos=ref_obj,
                      object_quat=ref_q, hand_expected=np.ones((1, 2), bool), act_qpos=np.arange(7, 48),
                      object_qpos=60, contact_adr=0, hand_weight=np.array([[1.0, 0.5]]))
    mine = R.T @ (ref_links[0, WRISTS[0]] - obj)  # the stale left wrist in the turned object's frame
    want = np.sum((mine - (ref_links[0, WRISTS[0]] - ref_obj[0])) ** 2)
    np.testing.assert_allclose(hand_object(ctx), [[0.0], [want]], atol=1e-12)
    view.link_pos[1, 0, WRISTS[0]] = moved[0]
    view.link_pos[1, 0, WRISTS[1]] = ref_links[0, WRISTS[1]]  # now the right one (weight 0.5) is stale
    mine = R.T @ (ref_links[0, WRISTS[1]] - obj)
    want = 0.5 * np.sum((mine - (ref_links[0, WRISTS[1]] - ref_obj[0])) ** 2)
    np.testing.assert_allclose(hand_object(ctx)[1], [want], atol=1e-12)
    assert np.all(hand_object(CostContext(**{**ctx.__dict__, "hand_weight": None})) == 0.0)


def test_grip_term_is_the_squeeze_shortfall_of_the_expected_hands():
    """One step, three rollouts; per hand link the sensor block is [found, fx, fy, fz] (N, world)."""
    nl = len(names.HAND_CONTACT_LINKS) // 2
    q = np.zeros((3, 1, 67))
    q[..., 3] = 1.0
    view = _view(q, len(names.TRACKED_LINKS))
    blocks = view.sensordata[..., : 8 * nl].reshape(3, 1, 2, nl, 4)
    blocks[0, 0, 0, 0] = [1, 30.0, 0, 0]  # left palm pushes 30 N: no shortfall; right hand touches nothing
    blocks[1, 0, 0, 0] = [1, 6.0, 0, 0]  # left: two links, 6 N + 8 N along y, net 10 N
    blocks[1, 0, 0, 1] = [1, 0, 8.0, 0]
    blocks[1, 0, 1, 2] = [1, 0, 0, -45.0]  # right: 45 N, more than enough
    blocks[2, 0, 0, 0] = [1, 15.0, 0, 0]  # left: 15 N, one half short
    ctx = CostContext(view=view, root_pos=np.zeros((1, 3)), root_quat=np.array([[1.0, 0, 0, 0]]),
                      link_pos=np.zeros((1, len(names.TRACKED_LINKS), 3)), joint_pos=np.zeros((1, 41)),
                      com=np.zeros((1, 3)), object_pos=np.zeros((1, 3)), object_quat=np.array([[1.0, 0, 0, 0]]),
                      hand_expected=np.array([[True, True]]), act_qpos=np.arange(7, 48), object_qpos=60,
                      contact_adr=0)
    np.testing.assert_allclose(grip(ctx, force_n=30.0), [[0.0 + 1.0], [(1 - np.hypot(6, 8) / 30) ** 2], [0.25 + 1.0]])
    only_left = CostContext(**{**ctx.__dict__, "hand_expected": np.array([[True, False]])})
    np.testing.assert_allclose(grip(only_left, force_n=30.0), [[0.0], [(1 - 10 / 30) ** 2], [0.25]])


def test_planted_feet_term_is_the_error_of_the_stance_feet_only():
    """Two rollouts, two steps: the left foot is the stance foot at step 0, both at step 1."""
    n_links = len(names.TRACKED_LINKS)
    q = np.zeros((2, 2, 67))
    q[..., 3] = 1.0
    view = _view(q, n_links)
    ref_links = np.zeros((2, n_links, 3))
    ref_links[:, ANKLES[0]] = [0.1, 0.1, 0.035]
    ref_links[:, ANKLES[1]] = [0.1, -0.1, 0.035]
    view.link_pos[:] = ref_links
    view.link_pos[0, :, ANKLES[0], 2] += 0.04  # rollout 0: the left heel rises 4 cm
    view.link_pos[1, :, ANKLES[1], :2] += [0.03, 0.0]  # rollout 1: the right foot slides 3 cm
    view.link_pos[:, :, 0] += 1.0  # the pelvis is off in both: not this term's business
    ctx = CostContext(view=view, root_pos=np.zeros((2, 3)), root_quat=np.tile([1.0, 0, 0, 0], (2, 1)),
                      link_pos=ref_links, joint_pos=np.zeros((2, 41)), com=np.zeros((2, 3)),
                      object_pos=np.zeros((2, 3)), object_quat=np.tile([1.0, 0, 0, 0], (2, 1)),
                      hand_expected=np.zeros((2, 2), bool), act_qpos=np.arange(7, 48), object_qpos=60,
                      contact_adr=0, stance=np.array([[True, False], [True, True]]))
    np.testing.assert_allclose(planted_feet(ctx), [[0.04**2, 0.04**2], [0.0, 0.03**2]], atol=1e-12)
    assert np.all(planted_feet(CostContext(**{**ctx.__dict__, "stance": None})) == 0.0)


def test_planner_is_deterministic_and_executes_its_controls(target):
    cfg = PlannerConfig(samples=8, iterations=1, horizon_knots=3, threads=2)
    short = target.head(0.3)
    a = Planner(cfg).plan(short)
    b = Planner(cfg).plan(short)
    assert a.completed and a.frames == short.frames
    np.testing.assert_array_equal(a.ctrl, b.ctrl)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert a.ctrl.dtype == np.float64 and np.array_equal(a.ctrl, a.ctrl.astype(np.float32).astype(np.float64))


def test_the_environment_replays_the_plan_exactly_and_judges_it(pm):
    from feasible.artifact import to_plan
    from feasible.judge import judge, replay_states

    ref = standing_reference("smallbox", seconds=0.4)
    bank = ReferenceBank.from_references({UNIT: ref})
    cfg = PlannerConfig(samples=8, iterations=1, horizon_knots=3, threads=1)
    res = Planner(cfg).plan(PlanTarget.from_bank(bank, 0))
    plan = to_plan(ref, res, pm, cfg)
    got = replay_states(plan, UNIT, res.frames - 1)
    np.testing.assert_array_equal(got, res.qpos)
    verdict = judge(plan, UNIT)
    assert verdict.success and verdict.end_frame == res.frames - 1 and verdict.reason == "end_of_reference"
    assert verdict.errors["E_anchor_p_cm"] < 2.0
    # a plan that holds its first targets while the reference walks away is judged a failure
    moved = ref.replace(qpos=ref.qpos + np.r_[[0.0, 0.0], np.zeros(34)] * 0)
    moved.qpos[:, 0] += np.linspace(0.0, 1.0, len(moved.qpos))
    bad = to_plan(moved, res, pm, cfg)
    v2 = judge(bad, UNIT)
    assert not v2.success and "pelvis_pos" in v2.reason


def _squeeze_case(pm, target: PlanTarget) -> PlanTarget:
    """The standing reference with the box between the palms: both hands expected from frame 10, the
    left hand alone in frames 4-9, no hand in frames 0-3 (beyond the ramp: none before frame 4 - ramp)."""
    d = mujoco.MjData(pm.model)
    d.qpos[: names.NQ_ROBOT] = target.qpos[0]
    mujoco.mj_kinematics(pm.model, d)
    palms = np.stack([d.site_xpos[pm.model.site(names.hand_name(s, names.HAND_LOCAL_PALM_SITE)).id]
                      for s in names.SIDES])
    expected = np.zeros((target.frames, 2), bool)
    expected[4:, 0] = True
    expected[10:, 1] = True
    quat = np.tile([np.cos(np.pi / 8), 0, 0, np.sin(np.pi / 8)], (target.frames, 1))  # turned 45 deg
    obj = np.tile(palms.mean(axis=0) + [0.05, 0, 0], (target.frames, 1))
    return dataclasses.replace(target, hand_expected=expected, object_pos=obj, object_quat=quat)


def _palm_push(pm, target: PlanTarget, offsets: np.ndarray, t: int, k: int) -> np.ndarray:
    """Linearised palm displacement (m, world) of side ``k``'s arm offsets at frame ``t``."""
    act = {a: i for i, a in enumerate(names.ACTUATORS)}
    arm = [act[j] for j in names.ARM_JOINTS if j.startswith(names.SIDES[k])]
    d = mujoco.MjData(pm.model)
    d.qpos[: names.NQ_ROBOT] = target.qpos[t]
    mujoco.mj_kinematics(pm.model, d)
    mujoco.mj_comPos(pm.model, d)
    jac = np.zeros((3, pm.model.nv))
    mujoco.mj_jacSite(pm.model, d, jac, None, pm.model.site(names.hand_name(names.SIDES[k],
                                                                              names.HAND_LOCAL_PALM_SITE)).id)
    return jac[:, pm.index.act_qvel[arm]] @ offsets[t, arm]


def test_squeeze_pushes_each_palm_depth_along_its_direction(pm, target):
    """``normal``: the palm moves ``depth`` along the inward normal of the box at its nearest point;
    ``opposing``: with both hands expected, ``depth`` towards the other palm (pushes cancel), else
    the normal; the ramp weights the depth; no offset far from contact; unknown directions refused."""
    case = _squeeze_case(pm, target)
    cfg = SqueezeConfig(depth=0.05, ramp_s=0.04)  # ramp of 2 frames at 50 Hz
    normal = squeeze_offsets(pm, case, cfg)
    opposing = squeeze_offsets(pm, case, SqueezeConfig(depth=0.05, ramp_s=0.04, direction="opposing"))
    sdf = object_sdf(objects.get("smallbox"))
    d = mujoco.MjData(pm.model)
    assert not normal[:2].any() and not opposing[:2].any()
    np.testing.assert_array_equal(normal[:10], opposing[:10])  # one hand only: the normal
    for t, k, w in ((2, 0, 1 / 3), (3, 0, 2 / 3), (12, 0, 1.0), (12, 1, 1.0), (8, 1, 1 / 3)):
        d.qpos[: names.NQ_ROBOT] = case.qpos[t]
        mujoco.mj_kinematics(pm.model, d)
        palms = [d.site_xpos[pm.model.site(names.hand_name(s, names.HAND_LOCAL_PALM_SITE)).id].copy()
                 for s in names.SIDES]
        local = quat_rotate(quat_conj(case.object_quat[t]), palms[k] - case.object_pos[t])
        n = -quat_rotate(case.object_quat[t], np.asarray(sdf.query(local[None])[2][0], float))
        n /= np.linalg.norm(n)
        assert _palm_push(pm, case, normal, t, k) @ n == pytest.approx(0.05 * w, rel=1e-6)
        if t >= 10:
            line = (palms[1 - k] - palms[k]) / np.linalg.norm(palms[1 - k] - palms[k])
            assert _palm_push(pm, case, opposing, t, k) @ line == pytest.approx(0.05, rel=1e-6)
            assert abs(n @ line) < 0.9  # the box is turned: the two directions differ
    act = {a: i for i, a in enumerate(names.ACTUATORS)}
    fingers = [act[names.hand_name("left", j)] for j in names.HAND_LOCAL_ACTUATED
               if not j.startswith("thumb_proximal_yaw")]
    np.testing.assert_allclose(normal[12, fingers], cfg.finger_close)
    with pytest.raises(ValueError, match="squeeze direction"):
        SqueezeConfig(direction="sideways")  # type: ignore[arg-type]

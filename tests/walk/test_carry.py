"""`walk.carry`: finding the captured carry and re-making it as the G1's own walk."""

from __future__ import annotations

import numpy as np
import pytest

from fixtures.walkup import carrying_interaction, holding_interaction, standing_interaction
from models import objects
from models.kinematics import RobotKinematics, full_qpos
from models.robot import names
from spatial.transforms import quat_conj, quat_mul, quat_rotate
from walk.carry import CarryConfig, CarrySpan, find_carry, remake_carry
from walk.measure import com_and_soles
from walk.seam import stance_frame


@pytest.fixture(scope="module")
def carry():
    inter, m0, m1 = holding_interaction()
    return inter, m0, m1, remake_carry(inter)


def test_the_carry_runs_between_the_planted_frames_next_to_the_carried_steps(carry):
    inter, m0, m1, _ = carry
    # frame m0 starts the first moving interval, m1 ends the last: the planted frames are m0 - 1 and m1 + 1
    assert find_carry(inter.qpos, inter.object_pose, inter.fps) == CarrySpan(m0 - 1, m1 + 1)


def test_no_carry_where_the_object_stays_or_the_feet_do_not_move():
    still = standing_interaction(n=40)
    assert find_carry(still.qpos, still.object_pose, still.fps) is None
    inter, _, _ = carrying_interaction(move_m=0.05, move_frames=5)  # 0.3 m/s: under the stepping speed
    assert find_carry(inter.qpos, inter.object_pose, inter.fps) is None
    inter, _, _ = carrying_interaction(move_m=0.1, move_frames=5)  # it steps, but moves less than min_shift_m
    assert find_carry(inter.qpos, inter.object_pose, inter.fps, CarryConfig()) is None
    assert remake_carry(still) is None


def test_the_remade_carry_keeps_both_seams_and_the_captured_frames_around_it(carry):
    inter, m0, m1, r = carry
    a, b = r.captured.start, r.captured.end
    start, end = r.rows
    assert start == a + 1 and len(r.qpos) == (a + 1) + (end - start) + (len(inter.qpos) - b)
    np.testing.assert_array_equal(r.qpos[:start], inter.qpos[:start])
    np.testing.assert_array_equal(r.qpos[end:], inter.qpos[b:])
    np.testing.assert_array_equal(r.object_pose[end:], inter.object_pose[b:])
    assert r.stance.shape == (end - start, 2)
    # the walk is slower than the slide: 0.6 m at the walk-up's steps takes longer than 1 s
    assert r.info["duration_s"] > (b - a) / inter.fps and r.info["mean_speed_m_s"] < 0.6
    # no jump into or out of the walk: frame-to-frame joint motion stays small across both seams
    qd = np.abs(np.diff(r.qpos[:, 7:], axis=0)).max(axis=1) * inter.fps
    assert qd[start - 2:end + 1].max() < 10.0


def test_the_footsteps_start_and_end_on_the_planted_feet(carry):
    inter, _, _, r = carry
    _, _, feet_a = stance_frame(inter.qpos[r.captured.start])
    _, _, feet_b = stance_frame(inter.qpos[r.captured.end])
    first = sorted(r.footsteps[:2].tolist(), key=lambda f: f[3])
    last = sorted(r.footsteps[-2:].tolist(), key=lambda f: f[3])
    np.testing.assert_allclose(np.array(first)[:, :3], feet_a, atol=1e-12)
    np.testing.assert_allclose(np.array(last)[:, :3], feet_b, atol=1e-12)
    assert np.all(np.abs(np.diff(r.footsteps[2:-2, 3])) == 1)  # the feet alternate


def test_the_walk_balances_and_its_stance_feet_stay_put(carry):
    inter, _, _, r = carry
    start, end = r.rows
    assert r.info["zmp_inside_frac"] >= 0.9
    _, soles, _ = com_and_soles(r.qpos[start:end])
    speed = np.linalg.norm(np.diff(soles[..., :2], axis=0), axis=-1) * inter.fps  # (n - 1, 2)
    planted = r.stance[1:] & r.stance[:-1]
    inner = np.zeros(len(speed), bool)
    inner[CarryConfig().blend_frames:-CarryConfig().blend_frames] = True  # the blends bend the seams
    assert speed[planted & inner[:, None]].mean() < 0.005  # m/s


@pytest.fixture(scope="module")
def held():
    inter, _, _ = carrying_interaction()
    return inter, remake_carry(inter, CarryConfig(posture="held"))


def _torso_and_wrists(qpos: np.ndarray):
    links = ("torso_link", "left_wrist_yaw_link", "right_wrist_yaw_link")
    fk = RobotKinematics(links=links, sites=())(full_qpos(qpos))
    return fk.link_pos, fk.link_quat


def test_the_upright_carry_walks_with_the_torso_upright_and_the_box_before_the_chest(carry):
    inter, _, _, r = carry
    cfg = CarryConfig()
    start, end = r.rows
    mid = slice(start + cfg.blend_frames + 20, end - cfg.blend_frames - 20)  # past the first double support
    lp, lq = _torso_and_wrists(r.qpos[mid])
    tp, tq = lp[:, 0], lq[:, 0]
    up = quat_rotate(tq, np.array([0.0, 0.0, 1.0]))
    assert np.degrees(np.arccos(up[:, 2])).max() < 5.0  # the torso link's z axis within 5 deg of vertical
    waist = [7 + names.BODY_JOINTS.index(j) for j in names.WAIST_JOINTS]
    assert np.abs(r.qpos[mid][:, waist]).max() < 0.1
    pose = r.object_pose[mid]
    rel = quat_rotate(quat_conj(tq), pose[:, :3] - tp)
    np.testing.assert_allclose(rel[:, 2], cfg.carry_height_m, atol=0.01)
    # the box's nearest point (largebox: a 0.335 x 0.338 x 0.36 m box) is chest_gap_m before the chest
    rq = quat_mul(quat_conj(tq), pose[:, 3:7])
    box = objects.get("largebox").primitives[0]
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    corners = np.asarray(box.pos) + (signs * np.asarray(box.size)) @ np.asarray(box.rotation).T
    nearest = np.array([(quat_rotate(q[None], corners) + p)[:, 0].min() for q, p in zip(rq, rel)])
    np.testing.assert_allclose(nearest, cfg.chest_front_m + cfg.chest_gap_m, atol=0.01)


def test_the_upright_carry_keeps_the_start_frames_grasp(carry):
    """Each wrist keeps its position in the object frame (the IK's figure bounds the drift)."""
    inter, _, _, r = carry
    start, end = r.rows
    a = r.captured.start
    lp, lq = _torso_and_wrists(np.vstack([inter.qpos[a:a + 1], r.qpos[start:end]]))
    pose = np.vstack([inter.object_pose[a:a + 1], r.object_pose[start:end]])
    for k in (1, 2):
        in_box = quat_rotate(quat_conj(pose[:, 3:7]), lp[:, k] - pose[:, :3])
        drift = np.linalg.norm(in_box - in_box[0], axis=1)
        assert drift.max() < r.info["ik_hand_err_max_cm"] / 100 + 0.01
    assert r.info["posture"] == "upright" and r.info["ik_hand_err_max_cm"] < 2.5


def test_a_grasp_out_of_the_hands_reach_is_carried_as_the_lift_ends(held):
    """The standing fixture's box is far from its hanging hands: the upright carry cannot hold it."""
    inter, _ = held
    r = remake_carry(inter)
    assert r.info["posture"] == "held"
    assert r.info["ik_hand_err_max_cm"] == 0.0


def test_the_held_carry_keeps_the_object_on_the_torso(held):
    """Here the box keeps one pose in the torso frame at both ends, so it keeps it along the whole walk."""
    inter, r = held
    start, end = r.rows
    fk = RobotKinematics(links=("torso_link",), sites=())(full_qpos(r.qpos[start - 1:end + 1]))
    tp, tq = fk.link_pos[:, 0], fk.link_quat[:, 0]
    pose = r.object_pose[start - 1:end + 1]
    rel = quat_rotate(quat_conj(tq), pose[:, :3] - tp)
    np.testing.assert_allclose(rel, np.broadcast_to(rel[0], rel.shape), atol=1e-6)
    rq = quat_mul(quat_conj(tq), pose[:, 3:7])
    np.testing.assert_allclose(np.abs(rq @ rq[0]), 1.0, atol=1e-9)


def test_the_remake_is_deterministic(carry):
    inter, _, _, r = carry
    again = remake_carry(inter)
    np.testing.assert_array_equal(again.qpos, r.qpos)
    np.testing.assert_array_equal(again.object_pose, r.object_pose)

"""`walk.carry`: finding the captured carry and re-making it as the G1's own walk."""

from __future__ import annotations

import numpy as np
import pytest

from fixtures.walkup import carrying_interaction, standing_interaction
from models.kinematics import RobotKinematics, full_qpos
from spatial.transforms import quat_conj, quat_mul, quat_rotate
from walk.carry import CarryConfig, CarrySpan, find_carry, remake_carry
from walk.measure import com_and_soles
from walk.seam import stance_frame


@pytest.fixture(scope="module")
def carry():
    inter, m0, m1 = carrying_interaction()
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


def test_the_object_rides_the_torso(carry):
    """Here the box keeps one pose in the torso frame at both ends, so it keeps it along the whole walk."""
    inter, _, _, r = carry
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

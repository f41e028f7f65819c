"""Walk-up pieces: placo model, starts, path, footsteps, blend, labels, backends, and one lipm walk."""

from __future__ import annotations

from importlib import metadata

import numpy as np
import pytest

from fixtures.walkup import standing_interaction
from spatial.transforms import quat_from_yaw
from walk import (
    GATE_KEYS,
    ApproachRequest,
    BackendUnavailable,
    SeamConfig,
    backend_names,
    failed_gates,
    get_backend,
    measure_prefix,
    select_seam,
    stratified_starts,
)
from walk import backend as backend_mod
from walk.blend import blend_to_seam
from walk.footsteps import place_footsteps
from walk.measure import sole_poses
from walk.path import PathConfig, plan_path
from walk.placo_robot import make_robot, set_row
from walk.seam import stance_frame


def test_placo_soles_match_the_mjcf():
    robot = make_robot()
    rng = np.random.default_rng(1)
    q = np.zeros(36)
    q[:3] = [0.3, -0.2, 0.8]
    q[3:7] = quat_from_yaw(0.4)
    q[7:] = rng.uniform(-0.3, 0.3, 29)
    set_row(robot, q)
    pos, _ = sole_poses(q[None])
    np.testing.assert_allclose(robot.get_T_world_left()[:3, 3], pos[0, 0], atol=1e-6)
    np.testing.assert_allclose(robot.get_T_world_right()[:3, 3], pos[0, 1], atol=1e-6)


def test_placo_constructor_warnings_go_to_debug_logging_not_the_console(capfd, caplog):
    import logging

    with caplog.at_level(logging.DEBUG, logger="walk.placo_robot"):
        make_robot()
    assert "Can't find" not in capfd.readouterr().err
    logged = [r for r in caplog.records if r.name == "walk.placo_robot"]
    assert {r.levelno for r in logged} == {logging.DEBUG}
    assert any("trunk frames" in r.getMessage() for r in logged)
    assert any("head frames" in r.getMessage() for r in logged)


def test_stratified_starts_are_seeded_spread_and_clear():
    target, obstacle = np.zeros(2), np.array([0.5, 0.0])
    a = stratified_starts(5, target, 0.0, obstacle, 0.3, seed=3)
    b = stratified_starts(5, target, 0.0, obstacle, 0.3, seed=3)
    c = stratified_starts(5, target, 0.0, obstacle, 0.3, seed=4)
    assert [s.azimuth for s in a] == [s.azimuth for s in b] != [s.azimuth for s in c]
    az = np.array([s.azimuth for s in a])
    assert np.all(np.floor(az / (2 * np.pi / 5)) == np.arange(5))  # one per stratum
    for s in a:
        assert 2.0 <= s.distance <= 4.0 and np.linalg.norm(s.position - obstacle) >= 0.3 + 0.3 + 0.1


def test_path_arrives_straight_along_the_heading_and_goes_around_the_object():
    target, heading = np.array([0.0, 0.0]), 0.0
    obstacle = np.array([0.55, 0.0])  # the object in front of the target stance
    start = np.array([3.0, 0.05])  # on the far side: the direct line crosses the object
    path = plan_path(start, target, heading, obstacle, 0.25, PathConfig())
    np.testing.assert_allclose(path.points[-1], target, atol=1e-9)
    np.testing.assert_allclose(path.points[0], start, atol=1e-9)
    last = path.points[path.s > path.length - 0.5]
    assert np.abs(last[:, 1]).max() < 1e-6 and np.allclose(path.yaw[path.s > path.length - 0.25], heading)
    assert len(path.vias) >= 1
    far = path.s < path.length - 0.6
    assert np.linalg.norm(path.points[far] - obstacle, axis=1).min() >= 0.25 + 0.3 + 0.1 - 0.02


def test_last_two_footsteps_are_exactly_the_target_feet():
    path = plan_path(np.array([-2.5, 1.0]), np.zeros(2), 0.0, np.array([0.6, 0.0]), 0.2)
    feet = np.array([[0.01, 0.12, 0.05], [-0.03, -0.13, -0.08]])
    steps = place_footsteps(path, feet, 0.22, 0.1, first_swing=1)
    side = steps[:, 3].astype(int)
    assert np.all(np.diff(side[1:]) != 0) and side[0] != side[1]
    for row in steps[-2:]:
        np.testing.assert_array_equal(row[:3], feet[int(row[3])])
    np.testing.assert_allclose(steps[:2, :2].mean(axis=0), path.points[0], atol=1e-9)
    assert np.linalg.norm(np.diff(steps[2:, :2], axis=0), axis=1).max() < 0.35


def test_blend_matches_seam_pose_and_velocity():
    fps, dt = 30.0, 1 / 30
    t = np.arange(40) * dt
    walk = np.zeros((40, 36))
    walk[:, 3] = 1
    walk[:, 0] = 0.2 * t
    walk[:, 7:] = 0.1 * np.sin(t)[:, None]
    seam = walk[-1].copy()
    seam[7:] += 0.05
    seam[:3] += [0.02, -0.01, 0.03]
    seam[3:7] = quat_from_yaw(0.05)
    nxt = seam.copy()
    nxt[7:] += 0.5 * dt
    nxt[3:7] = quat_from_yaw(0.05 + 0.3 * dt)
    pre = blend_to_seam(walk, seam, nxt, fps, 20)
    assert pre.shape == (39, 36)
    np.testing.assert_allclose(pre[:19], walk[:19])  # untouched before the blend
    v_before = (seam[7:] - pre[-1, 7:]) / dt
    np.testing.assert_allclose(v_before, 0.5, atol=0.05)  # seam velocity matched (to one frame of curvature)
    assert np.abs(np.diff(pre[:, 7:], axis=0) / dt).max() < 1.0


def test_plugin_backends_come_from_entry_points(monkeypatch):
    class Fake:
        name, version = "fake", "1"

        def __init__(self, ok: bool = True) -> None:
            self.ok = ok

        def available(self) -> bool:
            return self.ok

    ep = metadata.EntryPoint("fake", "tests_fake_backend:Fake", backend_mod.ENTRY_POINT_GROUP)
    broken = metadata.EntryPoint("broken", "no_such_module_here:Nothing", backend_mod.ENTRY_POINT_GROUP)
    monkeypatch.setattr(backend_mod.metadata, "entry_points", lambda group: [ep, broken])
    monkeypatch.setattr(metadata.EntryPoint, "load",
                        lambda self: Fake if self.name == "fake" else __import__(self.module))
    monkeypatch.setattr(backend_mod, "_REGISTRY", dict(backend_mod._REGISTRY))
    assert {"lipm", "fake", "broken"} <= set(backend_names())
    assert isinstance(get_backend("fake"), Fake)
    with pytest.raises(BackendUnavailable, match="'broken' failed to load"):
        get_backend("broken")
    with pytest.raises(BackendUnavailable, match="unknown"):
        get_backend("nope")
    backend_mod.register("off", lambda: Fake(ok=False))
    with pytest.raises(BackendUnavailable, match="'off' is not available here"):
        get_backend("off")


def test_lipm_walk_meets_the_gates_on_a_calm_seam():
    inter = standing_interaction(n=12)
    backend = get_backend("lipm")
    res = backend.generate(ApproachRequest(inter, azimuth=2.5, distance=2.2, seed=0))
    target, _, feet = stance_frame(inter.qpos[0])
    m = measure_prefix(res.qpos, inter.qpos, res.stance, inter.fps, inter.object_name, inter.object_pose[0], target)
    assert set(m) == set(GATE_KEYS)
    assert failed_gates(m) == [], m
    assert res.info["generation_s"] < 10 and res.qpos.shape[0] == res.stance.shape[0]
    np.testing.assert_allclose(res.footsteps[-2:, :2], feet[res.footsteps[-2:, 3].astype(int), :2])
    assert np.all(res.object_pose == inter.object_pose[0])  # static object in the prefix


def test_seam_is_the_calm_double_support_frame_in_the_window():
    inter = standing_interaction(n=30)
    q = inter.qpos.copy()
    q[:8, 0] += 0.05 * np.arange(8)[::-1]  # the pelvis slides for the first 8 frames (feet follow: no contact)
    seam = select_seam(q, 30.0)
    assert seam.index >= 7 and seam.both_feet and seam.root_speed_m_s < 1e-6
    late = select_seam(q, 30.0, SeamConfig(window_s=0.1))  # only frames 0-3 in the window: the least bad one
    assert late.index <= 3 and not late.both_feet


def test_placo_poses_do_not_depend_on_process_history():
    """placo draws from a global RNG; the backend and the fixtures seed it per call."""
    a = standing_interaction(n=1).qpos[0]
    make_robot().add_q_noise(0.1)  # unrelated placo use in between
    b = standing_interaction(n=1).qpos[0]
    np.testing.assert_array_equal(a, b)

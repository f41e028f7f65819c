"""The carry re-made as the G1's own walk: the stretch of an interaction where the object is held and the
feet step, replaced by placo's LIPM walk with the upper body and the object riding on it.

A person carries a box with brisk, short-support steps whose ZMP (the linear-inverted-pendulum estimate
from the centre of mass) rarely lies over the stance feet; the G1 cannot balance them at any pace
(docs/stages.md, ``feasible``). This module keeps what the capture says about the carry (where it starts
and ends, the route, the heading along it, the arms' and the object's pose) and re-makes how the feet get
there, with the walk-up's generator (``walk.lipm``).

Method, on the interaction (frame 0 = seam; world z up, metres, seconds, quaternions wxyz; steps 1 and 2
in ``walk.carry_route``):

1. ``find_carry``: the object counts as carried on frames where it is more than ``held_m`` from both its
   first and its last pose; a frame interval steps when a sole moves faster than ``step_speed_m_s``
   horizontally or rises ``step_height_m`` above the clip's lowest sole. The carry runs from the last
   frame with both feet planted before the first step taken while carried to the first frame with both
   feet planted after the last one (the frames next to the steps: as much of the captured lift and place
   as the feet allow stays). Stretches that move the stance centre less than ``min_shift_m`` and
   turn less than ``min_turn_rad`` are left as captured.
2. Footsteps: the stance centre follows the captured pelvis path (offset so it starts and ends at the
   planted stance centres), the heading the captured pelvis yaw; stance centres are spaced so that no
   step advances more than ``step_forward_m`` forward, ``step_lateral_m`` sideways or ``step_turn_rad``
   in yaw (an ellipsoid budget in the stance frame); each foot's offset in the stance frame
   morphs over ``morph_steps`` steps from the planted stance's to the walk's feet spacing, and back into
   the end stance's. The first two footsteps are the planted feet at the start, the last two those at
   the end (floor-projected).
3. ``placo.WalkPatternGenerator`` plans the CoM/ZMP of the robot *and the object* (the object's mass
   rides at its pose relative to the torso); whole-body IK (hard feet, CoM, trunk, upper body) follows it
   on the clip's frames, the CoM target moving from the start frame's height to the walk's during the
   first double support and to the end frame's during the last, the trunk turning from the ends' pelvis
   yaw and tilt to the walk's (upright, the feet's mean heading) the same way. The upper body:

   - ``posture = "upright"`` (default): the waist straightens, the pelvis stays upright, and the object
     moves to a carry pose before the chest (``_upright_relative``) while the hands hold it by the start
     frame's grasp (each wrist's pose in the object frame, as a torso-relative task); the object and the
     waist move there in the first double support and back into the end frame's in the last; the walk
     keeps ``upright_com_height_m``. Where the IK's wrists miss the grasp by more than ``max_hand_err_m``
     the walk is re-made ``held``.
   - ``posture = "held"``: the upper-body joints go from the start pose's to the end pose's and the object
     follows the torso at a relative pose interpolated the same way (bent over as a lift ends), the walk
     ``com_below_m`` under the two ends' mean CoM height (bent knees).

   The fingers are interpolated.
4. ``blend.blend_to_seam`` bends the walk's end into the end frame (pose and velocity) and, run
   backwards in time, its start into the start frame, so both seams are exact; joints are clipped to
   the MJCF range.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np

from models import objects
from models.kinematics import RobotKinematics, full_qpos, robot_model
from models.robot import names
from schemas.approach import CARRY_PHASE
from spatial.transforms import (
    mat_to_quat,
    quat_conj,
    quat_from_yaw,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_slerp,
    quat_to_mat,
    quat_yaw,
    wrap_angle,
)

from .backend import Interaction
from .blend import blend_to_seam
from .carry_route import CarryConfig, CarrySpan, carry_footsteps, find_carry
from .gates import GateConfig, cart_table_zmp, zmp_inside_support
from .lipm import humanoid_parameters, placo_footsteps
from .measure import com_and_soles
from .placo_robot import clip_to_joint_limits, make_robot, placo_session, robot_row, set_row

__all__ = ["CarryConfig", "CarrySpan", "RemadeCarry", "find_carry", "remake_carry", "CARRY_PHASE"]

log = logging.getLogger(__name__)

_TORSO = "torso_link"
_WRIST = "wrist_yaw_link"
_UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass
class RemadeCarry:
    """The interaction with its carry re-made.

    Attributes:
        qpos, finger_qpos, object_pose: ``(T', 36)``, ``(T', 24)``, ``(T', 7)`` the whole interaction.
        rows: ``(start, end)``: rows ``start .. end - 1`` of it are the generated walk.
        captured: the captured frames the walk replaces (``captured.start`` and ``captured.end`` are kept:
            rows ``start - 1`` and ``end``).
        footsteps: ``(F, 4)`` x, y, yaw, side (0 left, 1 right).
        stance: ``(end - start, 2)`` planned stance flags of the generated rows.
        info: figures (durations, speeds, ZMP inside the support of captured vs re-made, IK residuals).
    """

    qpos: np.ndarray
    finger_qpos: np.ndarray
    object_pose: np.ndarray
    rows: tuple[int, int]
    captured: CarrySpan
    footsteps: np.ndarray
    stance: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)


class _CarriedCoM:
    """Centre of mass (m, world) of the robot (MJCF, fingers open) and the object at a pose relative to the
    torso link; and the torso link's world pose."""

    def __init__(self, object_name: str) -> None:
        self.m = robot_model()
        self.d = mujoco.MjData(self.m)
        self.torso = self.m.body(_TORSO).id
        self.m_robot = float(self.m.body_subtreemass[1])
        obj = objects.get(object_name)
        self.m_obj = float(obj.mass)
        self.c_obj = np.asarray(obj.inertia.com, dtype=np.float64)

    def torso_pose(self, row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.d.qpos[:] = self.m.qpos0
        self.d.qpos[: names.NQ_ROBOT] = full_qpos(row[None])[0]
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)
        return self.d.xpos[self.torso].copy(), self.d.xquat[self.torso].copy()

    def __call__(self, row: np.ndarray, rel_pos: np.ndarray, rel_quat: np.ndarray) -> np.ndarray:
        tp, tq = self.torso_pose(row)
        pose = np.r_[tp + quat_rotate(tq, rel_pos), quat_mul(tq, rel_quat)]
        return self.with_object_at(self.d.subtree_com[1], pose)

    def with_object_at(self, robot_com: np.ndarray, object_pose: np.ndarray) -> np.ndarray:
        """The CoM of the robot (its CoM ``(..., 3)``) and the object at ``object_pose (..., 7)`` (world)."""
        obj_com = object_pose[..., :3] + quat_rotate(object_pose[..., 3:7], self.c_obj)
        return (self.m_robot * robot_com + self.m_obj * obj_com) / (self.m_robot + self.m_obj)


def _relative(torso: tuple[np.ndarray, np.ndarray], pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The object pose ``(7,)`` in the torso frame ``(pos, wxyz)``."""
    tp, tq = torso
    inv = quat_conj(tq)
    return quat_rotate(inv, pose[:3] - tp), quat_normalize(quat_mul(inv, pose[3:7]))


#: turns the frame's x axis onto z: ``ObjectModel.lowest_z`` of an orientation composed with it is the
#: object's smallest x (its nearest point to the chest) at that orientation
_X_TO_Z = np.array([np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0])


def _upright_relative(torso: tuple[np.ndarray, np.ndarray], pose: np.ndarray, object_name: str,
                      cfg: CarryConfig) -> tuple[np.ndarray, np.ndarray]:
    """The object pose ``(pos, wxyz)`` in the frame of an upright torso, for ``posture = "upright"``.

    The object keeps its world orientation of ``pose`` (the start frame's) relative to the torso's heading
    and its sideways offset from it; it is ``carry_height_m`` above the torso link frame, and its nearest
    point ``chest_gap_m`` in front of the chest (``chest_front_m`` along the torso's x)."""
    tp, tq = torso
    heading = quat_from_yaw(quat_yaw(tq))
    inv = quat_conj(heading)
    rel_q = quat_normalize(quat_mul(inv, pose[3:7]))
    nearest = objects.get(object_name).lowest_z(quat_mul(_X_TO_Z, rel_q))
    side = float(quat_rotate(inv, pose[:3] - tp)[1])
    return np.array([cfg.chest_front_m + cfg.chest_gap_m - nearest, side, cfg.carry_height_m]), rel_q


def _pose_mat(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = quat_to_mat(quat)
    t[:3, 3] = pos
    return t


def _tilt(q_wxyz: np.ndarray) -> np.ndarray:
    """The pelvis orientation with its yaw taken out (wxyz)."""
    return quat_normalize(quat_mul(quat_conj(quat_from_yaw(quat_yaw(q_wxyz))), q_wxyz))


def _smooth(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def _walk(q: np.ndarray, obj_pose: np.ndarray, span: CarrySpan, object_name: str, fps: float,
          cfg: CarryConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, dict[str, float]]:
    """Whole-body rows ``(N + 1, 36)`` of the walk from the start frame's stance to the end frame's, the
    planned stance flags ``(N + 1, 2)``, the footsteps, the object pose in the torso frame per row
    ``(N + 1, 7)`` (``posture = "upright"``; ``None`` for ``held``, where it is interpolated between the
    ends) and IK figures."""
    import placo

    wcfg = cfg.walk
    n_ss = max(4, int(round(wcfg.single_support_s * fps)))
    wcfg = replace(wcfg, single_support_timesteps=n_ss, single_support_s=n_ss / fps)
    qa, qb = q[span.start], q[span.end]
    com = _CarriedCoM(object_name)
    rel_a = _relative(com.torso_pose(qa), obj_pose[span.start])
    rel_b = _relative(com.torso_pose(qb), obj_pose[span.end])
    floor = float(com_and_soles(np.stack([qa, qb]))[1][..., 2].min())
    heights = [float(com(x, *r)[2]) - floor for x, r in ((qa, rel_a), (qb, rel_b))]
    if cfg.posture == "held":  # bent over as the ends are: below their CoM height
        lo, hi = cfg.com_height_range_m
        wcfg = replace(wcfg, com_height_m=float(np.clip(np.mean(heights) - cfg.com_below_m, lo, hi)))
    else:
        wcfg = replace(wcfg, com_height_m=cfg.upright_com_height_m)
    steps = carry_footsteps(q, span, cfg)
    params = humanoid_parameters(wcfg)

    robot = make_robot()
    set_row(robot, qa)
    upright = cfg.posture == "upright"
    if upright:  # the grasp: each wrist in the object frame, as the start frame holds it
        box_a = np.linalg.inv(_pose_mat(obj_pose[span.start, :3], obj_pose[span.start, 3:7]))
        grasp = {side: box_a @ robot.get_T_world_frame(f"{side}_{_WRIST}") for side in names.SIDES}
        rel_c = _upright_relative(com.torso_pose(qa), obj_pose[span.start], object_name, cfg)
    for side in names.SIDES:  # start the IK with bent knees: a straight knee is a singular local minimum
        knee = float(robot.get_joint(f"{side}_knee_joint"))
        bend = max(0.0, cfg.min_start_knee_rad - knee)
        robot.set_joint(f"{side}_knee_joint", knee + bend)
        for j in ("hip_pitch", "ankle_pitch"):  # keeping the sole's pitch
            robot.set_joint(f"{side}_{j}_joint", float(robot.get_joint(f"{side}_{j}_joint")) - bend / 2)
    robot.update_kinematics()
    solver = placo.KinematicsSolver(robot)
    dt = 1.0 / fps
    solver.dt = dt / wcfg.ik_iterations
    tasks = placo.WalkTasks()
    tasks.initialize_tasks(solver, robot)
    tasks.com_task.configure("com", "soft", wcfg.com_weight)
    tasks.left_foot_task.configure("left_foot", "hard", 1.0, 1.0)
    tasks.right_foot_task.configure("right_foot", "hard", 1.0, 1.0)
    if upright:
        tasks.trunk_orientation_task.configure("trunk", "soft", cfg.trunk_weight)
    posture = solver.add_joints_task()
    posture.configure("posture", "soft", cfg.posture_weight)
    if upright:  # the hands hold the object where the carry puts it; the arms' posture only regularises
        arms = solver.add_joints_task()
        arms.configure("arms", "soft", 1.0)
        hands = {side: solver.add_relative_frame_task(_TORSO, f"{side}_{_WRIST}", grasp[side])
                 for side in names.SIDES}
        for side, task in hands.items():
            task.configure(f"{side}_hand", "soft", cfg.hand_weight, cfg.hand_weight)
    knees = solver.add_joints_task()  # a weak pull keeps the IK off the straight-knee local minimum
    knees.set_joints({f"{side}_knee_joint": cfg.knee_rad for side in names.SIDES})
    knees.configure("knees", "soft", cfg.knee_weight)
    upper = [j for j in names.BODY_JOINTS if j not in names.LEG_JOINTS]
    cols = [7 + names.BODY_JOINTS.index(j) for j in upper]
    n_waist = len(names.WAIST_JOINTS)  # the upper body's first joints (``BODY_JOINTS`` order)
    tilt_a, tilt_b = _tilt(qa[3:7]), _tilt(qb[3:7])

    supports = placo.FootstepsPlanner.make_supports(placo_footsteps(steps, wcfg), 0.0, True,
                                                    params.has_double_support(), True)
    start_com = com(qa, *rel_a)
    start_com[2] = floor + wcfg.com_height_m  # the plan's height; `solve` ramps the targets from and to the ends'
    traj = placo.WalkPatternGenerator(robot, params).plan(supports, start_com, 0.0)
    t_end = float(traj.t_end)
    n = int(np.ceil(t_end * fps))
    times = np.clip(t_end - (n - np.arange(n + 1)) * dt, 0.0, t_end)
    rows = np.empty((n + 1, 36))
    rels = np.empty((n + 1, 7))
    stance = np.zeros((n + 1, 2), dtype=bool)
    com_err = np.zeros(n + 1)
    posture_err = np.zeros(n + 1)
    hand_err = np.zeros(n + 1)

    ds = params.startend_double_support_duration()

    def ends(t: float) -> tuple[float, float]:
        """How far the start and the end double supports are from letting the ends' pose go (1 at the ends)."""
        return 1.0 - float(_smooth(np.array(t / ds))), 1.0 - float(_smooth(np.array((t_end - t) / ds)))

    def walk_yaw(t: float) -> float:
        return float(quat_yaw(mat_to_quat(np.asarray(traj.get_R_world_trunk(t)))))

    # the trunk turns from the start frame's pelvis yaw to the walk's during the first double support and
    # back into the end frame's during the last (the walk's trunk yaw is its feet's mean heading)
    dyaw = [float(wrap_angle(quat_yaw(x[3:7]) - walk_yaw(t))) for x, t in ((qa, 0.0), (qb, t_end))]

    def targets(t: float) -> tuple[float, np.ndarray, np.ndarray]:
        u = float(_smooth(np.array(t / t_end)))
        tasks.update_tasks_from_trajectory(traj, t)
        r_walk = mat_to_quat(np.asarray(traj.get_R_world_trunk(t)))
        e_start, e_end = ends(t)
        turn = quat_from_yaw(e_start * dyaw[0] + e_end * dyaw[1])
        # upright while walking (as the walk-up); the ends' pelvis tilt (a person bends over a lift) fades
        # out during the first double support and back in during the last
        tilt = quat_mul(quat_slerp(_UPRIGHT, tilt_a, e_start), quat_slerp(_UPRIGHT, tilt_b, e_end))
        tasks.trunk_orientation_task.R_world_frame = quat_to_mat(quat_mul(turn, quat_mul(r_walk, tilt)))
        up = (1 - u) * qa[cols] + u * qb[cols]
        if not upright:
            posture.set_joints(dict(zip(upper, (float(v) for v in up))))
            return u, up, ((1 - u) * rel_a[0] + u * rel_b[0], quat_slerp(rel_a[1], rel_b[1], u))
        # the waist straightens and the object moves to the carry pose in the first double support, and
        # back into the end frame's in the last
        walking = max(0.0, 1.0 - e_start - e_end)
        up[:n_waist] = e_start * qa[cols[:n_waist]] + e_end * qb[cols[:n_waist]]
        posture.set_joints(dict(zip(upper[:n_waist], (float(v) for v in up[:n_waist]))))
        arms.set_joints(dict(zip(upper[n_waist:], (float(v) for v in up[n_waist:]))))
        rel = (e_start * rel_a[0] + e_end * rel_b[0] + walking * rel_c[0],
               quat_slerp(quat_slerp(rel_c[1], rel_a[1], e_start), rel_b[1], e_end))
        return u, up, rel

    def hold(rel) -> None:
        """The hands' targets in the torso frame: the grasp on the object at ``rel``."""
        box = _pose_mat(*rel)
        for side, task in hands.items():
            task.T_a_b = box @ grasp[side]

    def solve(rel, iterations: int) -> np.ndarray:
        target = np.asarray(traj.get_p_world_CoM(t_now)).copy()
        # the CoM sinks from the start frame's height to the walk's over the first double support and rises
        # to the end frame's over the last one (a height change in double support costs no balance)
        e_start, e_end = ends(t_now)
        target[2] += e_start * (heights[0] - wcfg.com_height_m) + e_end * (heights[1] - wcfg.com_height_m)
        for _ in range(iterations):
            if upright:
                hold(rel)
            # steer placo's URDF CoM by its offset from the robot-and-object CoM at the current configuration
            offset = np.asarray(robot.com_world()) - com(robot_row(robot), *rel)
            tasks.com_task.target_world = target + offset
            solver.solve(True)
            robot.update_kinematics()
        return target

    t_now = 0.0
    _, _, rel0 = targets(0.0)
    solver.enable_velocity_limits(False)
    solve(rel0, cfg.settle_iterations)
    solver.enable_velocity_limits(True)
    for k, t in enumerate(times):
        t_now = float(t)
        _, up, rel = targets(t_now)
        target = solve(rel, wcfg.ik_iterations)
        rows[k] = robot_row(robot)
        rels[k] = np.r_[rel[0], rel[1]]
        com_err[k] = float(np.linalg.norm(com(rows[k], *rel) - target))
        if upright:
            hold(rel)
            posture_err[k] = float(np.abs(rows[k, cols[:n_waist]] - up[:n_waist]).max())
            torso = robot.get_T_world_frame(_TORSO)
            hand_err[k] = max(float(np.linalg.norm(robot.get_T_world_frame(f"{side}_{_WRIST}")[:3, 3]
                                                   - (torso @ task.T_a_b)[:3, 3])) for side, task in hands.items())
        else:
            posture_err[k] = float(np.abs(rows[k, cols] - up).max())
        if traj.support_is_both(t_now):
            stance[k] = True
        else:
            stance[k, 0 if traj.support_side(t_now) == placo.HumanoidRobot_Side.left else 1] = True
    figures = {"com_height_m": wcfg.com_height_m, "ik_com_err_max_cm": float(100 * com_err.max()),
               "ik_upper_err_max_deg": float(np.degrees(posture_err.max())),
               "ik_hand_err_max_cm": float(100 * hand_err.max())}
    return rows, stance, steps, (rels if upright else None), figures


def _zmp_inside_frac(q: np.ndarray, obj_pose: np.ndarray, object_name: str, fps: float,
                     stance: np.ndarray | None, floor: float) -> float:
    """Fraction of frames of ``q (T, 36)`` whose robot-and-object cart-table ZMP lies over the supporting
    soles: planned ``stance (T, 2)`` where given, else soles within 1 cm of ``floor`` (m)."""
    robot_com, soles, yaw = com_and_soles(q)
    c = _CarriedCoM(object_name).with_object_at(robot_com, np.asarray(obj_pose, dtype=np.float64))
    supporting = soles[..., 2] < floor + 0.01 if stance is None else np.asarray(stance, dtype=bool)
    return float(zmp_inside_support(cart_table_zmp(c, soles, fps), soles, yaw, supporting, GateConfig()).mean())


def remake_carry(inter: Interaction, cfg: CarryConfig | None = None, seed: int = 0) -> RemadeCarry | None:
    """The interaction with its carry re-made (module docstring), or ``None`` where it has no carry walk
    (``find_carry``). Raises ``RuntimeError`` where placo's pattern generator or solver gives up."""
    cfg = cfg or CarryConfig()
    t0 = time.perf_counter()
    q = np.asarray(inter.qpos, dtype=np.float64)
    fq = np.asarray(inter.finger_qpos, dtype=np.float64)
    op = np.asarray(inter.object_pose, dtype=np.float64)
    fps = float(inter.fps)
    span = find_carry(q, op, fps, cfg)
    if span is None or span.start < 1 or span.end > len(q) - 2:
        return None
    with placo_session(seed):
        rows, stance, steps, rels, figures = _walk(q, op, span, inter.object_name, fps, cfg)
        if cfg.posture == "upright" and figures["ik_hand_err_max_cm"] > 100 * cfg.max_hand_err_m:
            log.warning("%s: the upright carry's grasp is %.1f cm out of the hands' reach; carrying it as the "
                        "lift ends instead (posture 'held')", inter.object_name, figures["ik_hand_err_max_cm"])
            cfg = replace(cfg, posture="held")
            rows, stance, steps, rels, figures = _walk(q, op, span, inter.object_name, fps, cfg)
    figures["posture"] = cfg.posture
    a, b = span.start, span.end
    walk = blend_to_seam(rows, q[b], q[b + 1], fps, cfg.blend_frames, cfg.blend_vel_frames)  # rows 0 .. N-1
    walk = blend_to_seam(walk[::-1], q[a], q[a - 1], fps, cfg.blend_frames, cfg.blend_vel_frames)[::-1]  # 1 .. N-1
    n_clipped = clip_to_joint_limits(walk)
    m = len(walk)
    u = _smooth(np.arange(1, m + 1) / (m + 1))[:, None]
    fingers = (1 - u) * fq[a] + u * fq[b]
    fk = RobotKinematics(links=(_TORSO,), sites=())(full_qpos(walk))
    tp, tq = fk.link_pos[:, 0], fk.link_quat[:, 0]
    if rels is not None:  # the walk's own rows 1 .. N - 1 (the blends keep the ends)
        rel_p, rel_q = rels[1:m + 1, :3], quat_normalize(rels[1:m + 1, 3:])
    else:
        com = _CarriedCoM(inter.object_name)
        rel_a, rel_b = _relative(com.torso_pose(q[a]), op[a]), _relative(com.torso_pose(q[b]), op[b])
        rel_p = (1 - u) * rel_a[0] + u * rel_b[0]
        rel_q = quat_slerp(np.broadcast_to(rel_a[1], (m, 4)), np.broadcast_to(rel_b[1], (m, 4)), u[:, 0])
    obj = np.c_[tp + quat_rotate(tq, rel_p), quat_normalize(quat_mul(tq, rel_q))]
    new_q = np.vstack([q[:a + 1], walk, q[b:]])
    new_fq = np.vstack([fq[:a + 1], fingers, fq[b:]])
    new_op = np.vstack([op[:a + 1], obj, op[b:]])
    floor = float(com_and_soles(q[[a, b]])[1][..., 2].min())
    zmp_captured = _zmp_inside_frac(q[a:b + 1], op[a:b + 1], inter.object_name, fps, None, floor)
    zmp_walk = _zmp_inside_frac(new_q[a:a + m + 2], new_op[a:a + m + 2], inter.object_name, fps,
                                np.vstack([[True, True], stance[1:m + 1], [True, True]]), floor)
    path = np.linalg.norm(np.diff(q[a:b + 1, :2], axis=0), axis=1).sum()
    info = {
        "captured_start_s": a / fps, "captured_end_s": b / fps, "captured_duration_s": (b - a) / fps,
        "duration_s": (m + 1) / fps, "path_length_m": float(path), "mean_speed_m_s": float(path * fps / (m + 1)),
        "captured_speed_m_s": float(path * fps / (b - a)), "n_footsteps": int(len(steps)),
        "zmp_inside_frac_captured": zmp_captured, "zmp_inside_frac": zmp_walk, "blend_clipped_values": n_clipped,
        "generation_s": time.perf_counter() - t0, **figures,
    }
    return RemadeCarry(new_q, new_fq, new_op, (a + 1, a + 1 + m), span, steps, stance[1:m + 1], info)

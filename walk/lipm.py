"""The default ``lipm`` approach backend: placo's LIPM walk pattern generator plus whole-body IK.

Pipeline for one request (world frame z up, metres, seconds, wxyz):

1. target stance = the seam frame's soles (MJCF FK), heading = their mean yaw;
2. start = target centre + ``distance`` along ``heading + pi + azimuth``;
3. path (``path.plan_path``) and footsteps (``footsteps.place_footsteps``, last two = target feet);
4. ``placo.WalkPatternGenerator`` plans CoM/ZMP (LIPM, ZMP inside the support with a margin) and
   swing-foot trajectories on ticks equal to the clip's frames (single support rounded to whole
   frames; sampling between ticks put single frames' ZMP outside the support); ``placo.WalkTasks``
   (hard feet, CoM weight ``com_weight``, trunk) plus a soft posture task (arms swinging in
   anti-phase with the feet, waist still) are solved by placo's kinematics solver from a bent-knee
   start (a straight knee is a singular local minimum). The CoM target is shifted by the URDF-MJCF
   CoM offset (the MJCF carries the Inspire hands) re-measured before every solver iteration, so
   the MJCF CoM follows the plan. During the final double support the posture, CoM, trunk and
   feet targets move to the seam frame's;
5. ``blend.blend_to_seam`` matches the seam pose and velocity exactly; joints the blend pushes past
   the MJCF range are clipped to it (counted in ``info["blend_clipped_values"]``).

Retries (``request.attempt``): 1 = smaller steps, 2 = path jitter, 3+ = new seed (caller).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np

from models import objects
from models.kinematics import full_qpos, robot_model
from models.robot import names
from spatial.transforms import mat_to_quat, quat_rotate, quat_slerp, quat_to_mat

from .backend import ApproachRequest, ApproachResult, register
from .blend import blend_to_seam
from .footsteps import place_footsteps
from .measure import sole_frames
from .path import PathConfig, plan_path
from .placo_robot import clip_to_joint_limits, make_robot, placo_session, robot_row, set_row
from .seam import stance_frame

__all__ = ["LipmConfig", "LipmBackend", "object_footprint", "humanoid_parameters", "placo_footsteps"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LipmConfig:
    """Walk parameters, measured to give ZMP-consistent, balanced walk-ups on the G1 (docs/stages.md, approach)."""

    single_support_s: float = 0.4  # rounded to whole frames: planner ticks = the clip's frames (see generate)
    single_support_timesteps: int = 12
    double_support_ratio: float = 0.25
    startend_double_support_ratio: float = 2.5
    com_height_m: float = 0.6  # walking CoM height (m) when ``adapt_com_height`` is off
    adapt_com_height: bool = False  # walk at the seam's CoM height minus ``com_below_seam_m``, clipped
    com_below_seam_m: float = 0.03
    com_height_range_m: tuple[float, float] = (0.52, 0.64)
    foot_length_m: float = 0.19
    foot_width_m: float = 0.07
    feet_spacing_m: float = 0.22
    zmp_margin_m: float = 0.015
    foot_height_m: float = 0.03
    step_m: float = 0.15  # stance-centre advance per step (each foot moves ~2x this)
    morph_m: float = 0.3  # path length over which the footsteps morph into the target feet
    com_weight: float = 1e4
    posture_weight: float = 1.0
    arm_swing_rad_per_m: float = 1.5
    blend_frames: int = 24
    blend_vel_frames: int = 8
    tilted_final_feet: bool = False  # True: final footsteps = the seam soles' 6D frames; False: flat, then morphed
    ik_iterations: int = 2
    path: PathConfig = PathConfig()


_NOMINAL = {"shoulder_pitch": 0.25, "shoulder_roll": 0.18, "elbow": 0.9}
_BENT_LEG = {"hip_pitch": -0.3, "knee": 0.6, "ankle_pitch": -0.3}


def object_footprint(object_name: str, pose: np.ndarray) -> tuple[np.ndarray, float]:
    """``(centre xy (2,), radius (m))`` of the object's bounding box in the floor plane at ``pose``."""
    obj = objects.get(object_name)
    b = np.asarray(obj.bounds, dtype=np.float64).reshape(2, 3)
    corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
    world = quat_rotate(np.asarray(pose[3:7])[None], corners) + pose[:3]
    c = world[:, :2].mean(axis=0)
    return c, float(np.linalg.norm(world[:, :2] - c, axis=1).max())


def _frame(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:3, 3] = [x, y, z]
    return t


def _interp_frame(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    """4x4 frame ``w`` of the way from ``a`` to ``b`` (position lerp, rotation slerp)."""
    out = np.eye(4)
    out[:3, 3] = (1 - w) * a[:3, 3] + w * b[:3, 3]
    out[:3, :3] = quat_to_mat(quat_slerp(mat_to_quat(a[:3, :3]), mat_to_quat(b[:3, :3]), w))
    return out


def humanoid_parameters(cfg: LipmConfig):
    """``placo.HumanoidParameters`` of a walk (timings, CoM height, feet, ZMP margin)."""
    import placo

    p = placo.HumanoidParameters()
    p.single_support_duration = cfg.single_support_s
    p.single_support_timesteps = cfg.single_support_timesteps
    p.double_support_ratio = cfg.double_support_ratio
    p.startend_double_support_ratio = cfg.startend_double_support_ratio
    p.planned_timesteps = 1000
    p.walk_com_height = cfg.com_height_m
    p.walk_foot_height = cfg.foot_height_m
    p.walk_trunk_pitch = 0.0
    p.walk_foot_rise_ratio = 0.2
    p.foot_length = cfg.foot_length_m
    p.foot_width = cfg.foot_width_m
    p.feet_spacing = cfg.feet_spacing_m
    p.zmp_margin = cfg.zmp_margin_m
    p.foot_zmp_target_x = 0.0
    p.foot_zmp_target_y = 0.0
    return p


def placo_footsteps(steps: np.ndarray, cfg: LipmConfig, final_frames: np.ndarray | None = None):
    """``placo.Footsteps`` of ``steps (F, 4)`` (x, y, yaw, side; flat on the floor); the last two take
    ``final_frames (2, 4, 4)`` (left, right sole frames) where given."""
    import placo

    footsteps = placo.Footsteps()
    for i, (x, y, yaw, side) in enumerate(steps):
        f = placo.Footstep(cfg.foot_width_m, cfg.foot_length_m)
        f.side = placo.HumanoidRobot_Side.left if side == 0 else placo.HumanoidRobot_Side.right
        f.frame = final_frames[int(side)] if (final_frames is not None and i >= len(steps) - 2) else _frame(x, y, yaw)
        footsteps.append(f)
    return footsteps


class _MjCoM:
    """Whole-robot CoM (m, world) of one ``(36,)`` row on the MJCF (the model the simulation uses)."""

    def __init__(self) -> None:
        self.m = robot_model()
        self.d = mujoco.MjData(self.m)

    def __call__(self, row: np.ndarray) -> np.ndarray:
        self.d.qpos[:] = self.m.qpos0
        self.d.qpos[: names.NQ_ROBOT] = full_qpos(row[None])[0]
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)
        return self.d.subtree_com[1].copy()


@dataclass
class _WholeBody:
    """The placo robot, its kinematics solver and tasks for one walk-up, and the seam targets the final
    double support blends into (joint angles in rad, CoM in m, world; pelvis wxyz)."""

    robot: Any
    solver: Any
    tasks: Any
    posture: Any
    legs: Any
    upper: list[str]
    nominal: dict[str, float]
    seam_joints: dict[str, float]
    seam_com: np.ndarray
    seam_rot: np.ndarray


class LipmBackend:
    name = "lipm"

    def __init__(self, cfg: LipmConfig = LipmConfig()) -> None:
        import placo

        self.cfg = cfg
        self.version = f"placo-{getattr(placo, '__version__', '0.10')}-lipm1"

    def available(self) -> bool:
        try:
            import placo  # noqa: F401
        except ImportError:
            return False
        return True

    @staticmethod
    def _seam_com(robot, seam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """MJCF CoM (m, world) and pelvis wxyz at the seam frame; leaves the robot's joints as they were."""
        keep = {j: float(robot.get_joint(j)) for j in names.BODY_JOINTS}
        keep_base = robot.get_T_world_fbase().copy()
        set_row(robot, seam)
        com = _MjCoM()(seam)
        robot.set_T_world_fbase(keep_base)
        for j, v in keep.items():
            robot.set_joint(j, v)
        robot.update_kinematics()
        return com, np.asarray(seam[3:7], dtype=np.float64)

    def generate(self, request: ApproachRequest) -> ApproachResult:
        """One walk-up prefix; deterministic for a request (placo's RNG is seeded with ``request.seed``)."""
        with placo_session(request.seed):
            return self._generate(request)

    def _generate(self, request: ApproachRequest) -> ApproachResult:
        t0 = time.perf_counter()
        inter = request.interaction
        cfg = self._request_config(request)
        seam = inter.qpos[0]
        target, heading, target_feet = stance_frame(seam)
        seam_feet = sole_frames(seam[None])[0]
        start, path, steps = self._footsteps(request, cfg, target, heading, target_feet)
        if cfg.adapt_com_height:  # a walk near the seam's height avoids a big rise/squat in the final blend
            lo, hi = cfg.com_height_range_m
            z = float(_MjCoM()(seam)[2] - min(seam_feet[:, 2, 3]))
            cfg = replace(cfg, com_height_m=float(np.clip(z - cfg.com_below_seam_m, lo, hi)))
        params = humanoid_parameters(cfg)
        wb = self._whole_body(cfg, seam, steps, inter.fps)
        traj = self._pattern(cfg, params, wb.robot, steps, seam_feet)
        rows, stance, zmp = self._follow(cfg, params, wb, traj, seam_feet, inter.fps)
        walk_end = rows[-1].copy()
        prefix, n_clipped = self._blend(cfg, rows, seam, inter.qpos[1], inter.fps)
        gen_s = time.perf_counter() - t0
        p, dt = prefix.shape[0], 1.0 / inter.fps
        return ApproachResult(
            qpos=prefix,
            finger_qpos=np.repeat(inter.finger_qpos[:1], p, axis=0),
            object_pose=np.repeat(inter.object_pose[:1], p, axis=0),
            footsteps=steps, path=path.points, stance=stance[:-1], zmp=zmp[:-1],
            info={
                "backend": self.name, "version": self.version, "generation_s": gen_s,
                "path_length_m": path.length, "duration_s": p * dt, "mean_speed_m_s": path.length / max(p * dt, 1e-9),
                "n_footsteps": int(steps.shape[0]), "n_vias": int(path.vias.shape[0]),
                "start_xy": start.tolist(), "target_xy": target.tolist(), "heading_rad": heading,
                "walk_end_joint_err_deg": float(np.degrees(np.abs(walk_end[7:] - seam[7:]).max())),
                "walk_end_root_err_cm": float(100 * np.linalg.norm(walk_end[:3] - seam[:3])),
                "step_m": cfg.step_m, "com_height_m": cfg.com_height_m, "blend_clipped_values": n_clipped,
            },
        )

    def _request_config(self, request: ApproachRequest) -> LipmConfig:
        """The config of one try: smaller steps on a retry; single support in whole frames of the clip."""
        cfg = self.cfg
        if request.attempt >= 1:
            cfg = replace(cfg, step_m=cfg.step_m * 0.75, blend_frames=int(cfg.blend_frames * 1.25))
        fps = request.interaction.fps
        # planner ticks on the output frames: sampling the plan between its ticks put the planned ZMP
        # up to a tick off its support phase (measured: single frames outside the support polygon)
        n_ss = max(4, int(round(cfg.single_support_s * fps)))
        return replace(cfg, single_support_timesteps=n_ss, single_support_s=n_ss / fps)

    @staticmethod
    def _footsteps(request: ApproachRequest, cfg: LipmConfig, target: np.ndarray, heading: float,
                   target_feet: np.ndarray):
        """Start (xy, m), path around the object and footsteps ``(x, y, yaw, side)`` ending at the target feet."""
        inter = request.interaction
        obj_c, obj_r = object_footprint(inter.object_name, inter.object_pose[0])
        ang = heading + np.pi + request.azimuth
        start = target + request.distance * np.array([np.cos(ang), np.sin(ang)])
        rng = np.random.default_rng(request.seed)
        jitter = rng.normal(0.0, 0.3, 2) if request.attempt >= 2 else None
        path = plan_path(start, target, heading, obj_c, obj_r, cfg.path, jitter=jitter)
        steps = place_footsteps(path, target_feet, cfg.feet_spacing_m, cfg.step_m, first_swing=int(rng.integers(2)),
                                morph_m=cfg.morph_m)
        return start, path, steps

    def _whole_body(self, cfg: LipmConfig, seam: np.ndarray, steps: np.ndarray, fps: float) -> _WholeBody:
        """The placo robot at its bent-knee start on the first footsteps, and its solver and tasks."""
        import placo

        robot = make_robot()
        for side, v in (("left", 1.0), ("right", -1.0)):
            robot.set_joint(f"{side}_shoulder_pitch_joint", _NOMINAL["shoulder_pitch"])
            robot.set_joint(f"{side}_shoulder_roll_joint", v * _NOMINAL["shoulder_roll"])
            robot.set_joint(f"{side}_elbow_joint", _NOMINAL["elbow"])
            for j, v in _BENT_LEG.items():  # start with bent knees: a straight knee is a singular local minimum
                robot.set_joint(f"{side}_{j}_joint", v)
        seam_com, seam_rot = self._seam_com(robot, seam)
        solver = placo.KinematicsSolver(robot)
        solver.enable_velocity_limits(True)
        dt = 1.0 / fps
        solver.dt = dt / cfg.ik_iterations
        tasks = placo.WalkTasks()
        tasks.initialize_tasks(solver, robot)
        tasks.com_task.configure("com", "soft", cfg.com_weight)
        posture = solver.add_joints_task()
        posture.configure("posture", "soft", cfg.posture_weight)
        upper = [j for j in names.BODY_JOINTS if j not in names.LEG_JOINTS]
        seam_joints = dict(zip(names.BODY_JOINTS, (float(v) for v in seam[7:])))
        nominal = {j: float(robot.get_joint(j)) for j in upper}
        posture.set_joints(nominal)
        legs = solver.add_joints_task()
        legs.set_joints({j: seam_joints[j] for j in names.LEG_JOINTS})
        legs.configure("legs", "soft", 0.0)
        left0 = steps[:2][steps[:2, 3] == 0][0]  # reach_initial_pose takes the left sole frame
        tasks.reach_initial_pose(_frame(left0[0], left0[1], left0[2]), cfg.feet_spacing_m, cfg.com_height_m, 0.0)
        # feet exact from here on (soft feet let the posture and CoM targets drag them)
        tasks.left_foot_task.configure("left_foot", "hard", 1.0, 1.0)
        tasks.right_foot_task.configure("right_foot", "hard", 1.0, 1.0)
        return _WholeBody(robot, solver, tasks, posture, legs, upper, nominal, seam_joints, seam_com, seam_rot)

    @staticmethod
    def _pattern(cfg: LipmConfig, params, robot, steps: np.ndarray, seam_feet: np.ndarray):
        """placo's LIPM walk pattern (CoM, ZMP, swing feet) over the footsteps, from the robot's CoM."""
        import placo

        # the last two are the seam soles exactly with tilted_final_feet (6D frames, possibly off the floor)
        footsteps = placo_footsteps(steps, cfg, seam_feet if cfg.tilted_final_feet else None)
        supports = placo.FootstepsPlanner.make_supports(footsteps, 0.0, True, params.has_double_support(), True)
        walk = placo.WalkPatternGenerator(robot, params)
        return walk.plan(supports, robot.com_world(), 0.0)

    def _follow(self, cfg: LipmConfig, params, wb: _WholeBody, traj, seam_feet: np.ndarray,
                fps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Whole-body IK along the pattern on the clip's frames, ending at the trajectory's end: rows
        ``(n + 1, 36)``, stance flags ``(n + 1, 2)`` (left, right) and the planned ZMP ``(n + 1, 2)`` (m)."""
        import placo

        dt = 1.0 / fps
        robot, tasks, legs, posture = wb.robot, wb.tasks, wb.legs, wb.posture
        t_end = float(traj.t_end)
        n = int(np.ceil(t_end * fps))
        times = np.clip(t_end - (n - np.arange(n + 1)) * dt, 0.0, t_end)
        end_ds = params.startend_double_support_duration()
        omega = np.sqrt(9.81 / cfg.com_height_m)
        rows = np.empty((n + 1, 36))
        stance = np.zeros((n + 1, 2), dtype=bool)
        zmp = np.empty((n + 1, 2))
        mj = _MjCoM()
        for k, t in enumerate(times):
            tasks.update_tasks_from_trajectory(traj, t)
            w = float(np.clip((t - (t_end - end_ds)) / end_ds, 0.0, 1.0))
            w = w * w * (3 - 2 * w)
            tl, tr = traj.get_T_world_left(t), traj.get_T_world_right(t)
            yaw_t = np.arctan2(*(tl[:2, 0] + tr[:2, 0])[::-1])
            fwd = np.array([np.cos(yaw_t), np.sin(yaw_t), 0.0])
            d = float((tl[:3, 3] - tr[:3, 3]) @ fwd)
            tgt = dict(wb.nominal)
            tgt["left_shoulder_pitch_joint"] += cfg.arm_swing_rad_per_m * d
            tgt["right_shoulder_pitch_joint"] -= cfg.arm_swing_rad_per_m * d
            if w > 0:
                tgt = {j: (1 - w) * tgt[j] + w * wb.seam_joints[j] for j in wb.upper}
                legs.configure("legs", "soft", w * cfg.posture_weight)
                tasks.com_task.target_world = (1 - w) * np.asarray(traj.get_p_world_CoM(t)) + w * wb.seam_com
                # the (flat) final feet turn into the seam soles (height and tilt) during the final double support
                for task, t_foot, side in ((tasks.left_foot_task, tl, 0), (tasks.right_foot_task, tr, 1)):
                    task.T_world_frame = _interp_frame(np.asarray(t_foot), seam_feet[side], w)
                r_walk = mat_to_quat(np.asarray(traj.get_R_world_trunk(t)))
                tasks.trunk_orientation_task.R_world_frame = quat_to_mat(quat_slerp(r_walk, wb.seam_rot, w))
            posture.set_joints(tgt)
            # the MJCF (with the hands) is what must balance: steer the URDF CoM by the URDF-MJCF CoM
            # offset, re-measured at the current configuration before every solver iteration
            com_target = np.asarray(tasks.com_task.target_world).copy()
            for _ in range(cfg.ik_iterations):
                com_offset = np.asarray(robot.com_world()) - mj(robot_row(robot))
                tasks.com_task.target_world = com_target + com_offset
                wb.solver.solve(True)
                robot.update_kinematics()
            rows[k] = robot_row(robot)
            if traj.support_is_both(t):
                stance[k] = True
            else:
                stance[k, 0 if traj.support_side(t) == placo.HumanoidRobot_Side.left else 1] = True
            zmp[k] = np.asarray(traj.get_p_world_ZMP(t, omega))[:2]
        return rows, stance, zmp

    @staticmethod
    def _blend(cfg: LipmConfig, rows: np.ndarray, seam: np.ndarray, seam_next: np.ndarray,
               fps: float) -> tuple[np.ndarray, int]:
        """The prefix blended into the seam (pose and velocity), joints clipped to the MJCF range; and how
        many joint values the clip changed."""
        prefix = blend_to_seam(rows, seam, seam_next, fps, cfg.blend_frames, cfg.blend_vel_frames)
        # the blend may push a joint that sits near its range at the seam past it: clip to the MJCF range
        # (the seam frame itself is never changed; the clipped frames are counted in info)
        n_clipped = clip_to_joint_limits(prefix)
        return prefix, n_clipped


register("lipm", LipmBackend)

"""Contact-aware inverse-dynamics feed-forward: PD targets that produce a reference's joint torques.

The environment drives every joint with a PD position actuator,
``tau = kp (u - q) - kd qd``. Holding the reference's own joint angles as
targets (``u = q_ref``) therefore leaves each loaded joint short by
``tau / kp`` (the G1's knees sag ~5 cm standing). This module computes the
torques the reference needs and folds them into the targets::

    u = q_ref + (tau_id + kd qd_ref) / kp        (clipped to the actuator ranges)

``tau_id`` comes from MuJoCo's inverse dynamics (``mj_inverse``) of the robot
with the object, contacts disabled, at the reference's positions, velocities
and (smoothed, finite-difference) accelerations, after removing what contacts
must supply:

* the object, while it is carried (hands expected in contact and the object
  lifted above where it rests): its inverse-dynamics wrench ``m (a - g)`` is
  supplied by the palms, split between the hands expected in contact; the
  robot's joints feel the reaction through each palm's Jacobian;
* the floating base: its six generalised forces cannot be actuated, so they
  are supplied by the stance feet (a foot is in stance when its ankle frame is
  within ``stance_height_m`` of the floor and slower than ``stance_speed_m_s``;
  with neither, the lower foot: a foot in the air cannot push). The feet's
  wrenches are the least-squares (slightly regularised) solution of
  ``J_root^T W = f_root``; what is left
  over (``residual``) measures how far the reference is from being
  dynamically consistent.

Frames: world z up; torques in N m, forces in N.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from env.model import EnvModel
from feasible.target import PlanTarget
from models.robot import names
from spatial.transforms import quat_conj, quat_rotate

__all__ = ["FeedforwardConfig", "Feedforward", "feedforward_targets", "stance_feet"]

F64 = NDArray[np.float64]

FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
#: sole centre in the ankle-roll frame (m)
SOLE = np.array([0.045, 0.0, -0.035])
PALM_SITES = tuple(names.hand_name(s, names.HAND_LOCAL_PALM_SITE) for s in names.SIDES)


@dataclass(frozen=True)
class FeedforwardConfig:
    """stance_height_m: ankle-roll frame height (m) below which a foot can be in stance (the sole is
    3.5 cm below it, so 1 cm of slack: the retarget keeps held soles within 5 mm of the floor and a
    captured step lands a few mm higher; at 2 mm of slack no foot was in stance in 89 % of a captured
    carry walk's frames); stance_speed_m_s: and slower than this (m/s); smooth_frames: moving-average
    window of the finite-difference accelerations (frames, odd); regularization: of the foot-wrench
    least squares; carried_height_m: the object counts as carried when the hands are expected on it
    and it is this much above its height at frame 0; gravity_only: ignore the reference accelerations
    (quasi-static torques)."""

    stance_height_m: float = 0.045
    stance_speed_m_s: float = 0.15
    smooth_frames: int = 5
    regularization: float = 1e-3
    carried_height_m: float = 0.01
    gravity_only: bool = False


@dataclass(frozen=True)
class Feedforward:
    """targets (T, 41): PD targets (rad); torque (T, 41): the feed-forward torques (N m, before
    the effort limits); stance (T, 2) bool; carried (T,) bool; residual (T,): norm of the base wrench
    the feet could not supply (N, N m)."""

    targets: F64
    torque: F64
    stance: NDArray[np.bool_]
    carried: NDArray[np.bool_]
    residual: F64


def _smooth(x: F64, k: int) -> F64:
    if k <= 1:
        return x
    pad = k // 2
    xp = np.concatenate([np.repeat(x[:1], pad, 0), x, np.repeat(x[-1:], pad, 0)])
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), xp]), axis=0)
    return (c[k:] - c[:-k]) / k


def _point_jacobian(m: mujoco.MjModel, d: mujoco.MjData, body: int, point: F64) -> F64:
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, jr, point, body)
    return np.vstack([jp, jr])


def stance_feet(target: PlanTarget, cfg: FeedforwardConfig) -> NDArray[np.bool_]:
    """``(T, 2)`` the feet (left, right) that carry the body at each frame of ``target``: low and slow
    enough (`FeedforwardConfig`), or, where neither is, the lower one (ties: both)."""
    idx = [names.TRACKED_LINKS.index(f) for f in FEET]
    p = target.link_pos[:, idx]
    v = np.linalg.norm(np.gradient(p, 1.0 / target.fps, axis=0), axis=-1)
    on = (p[..., 2] < cfg.stance_height_m) & (v < cfg.stance_speed_m_s)
    z = p[..., 2]
    lower = z <= z.min(axis=1, keepdims=True)
    return np.where(on.any(axis=1, keepdims=True), on, lower)


def feedforward_targets(em: EnvModel, target: PlanTarget, cfg: FeedforwardConfig | None = None) -> Feedforward:
    """The feed-forward PD targets of ``target`` on the environment model ``em`` (module docstring)."""
    cfg = cfg or FeedforwardConfig()
    ix = em.index
    m = copy.deepcopy(em.model)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    n, nr = target.frames, names.NV_ROBOT
    qacc = np.zeros_like(target.qvel) if cfg.gravity_only else _smooth(
        np.gradient(target.qvel, 1.0 / target.fps, axis=0), cfg.smooth_frames)
    obj_acc = np.zeros((n, 6)) if cfg.gravity_only else _smooth(
        np.gradient(target.object_vel, 1.0 / target.fps, axis=0), cfg.smooth_frames)
    stance = stance_feet(target, cfg)
    lifted = target.object_pos[:, 2] > target.object_pos[0, 2] + cfg.carried_height_m
    carried = target.hand_expected.any(axis=1) & lifted
    feet = [m.body(f).id for f in FEET]
    palms = [m.site(s).id for s in PALM_SITES]
    oq, ov = ix.object_qpos, ix.object_qvel
    torque = np.zeros((n, len(ix.act_qvel)))
    residual = np.zeros(n)
    for t in range(n):
        d.qpos[:] = 0.0
        d.qpos[: names.NQ_ROBOT] = target.qpos[t]
        d.qpos[oq:oq + 3], d.qpos[oq + 3:oq + 7] = target.object_pos[t], target.object_quat[t]
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        if not cfg.gravity_only:
            d.qvel[:nr] = target.qvel[t]
            d.qacc[:nr] = qacc[t]
            # the object's free joint: linear (world) and angular (body frame) rates
            d.qvel[ov:ov + 3] = target.object_vel[t, :3]
            d.qvel[ov + 3:ov + 6] = quat_rotate(quat_conj(target.object_quat[t]), target.object_vel[t, 3:])
            d.qacc[ov:ov + 3] = obj_acc[t, :3]
            d.qacc[ov + 3:ov + 6] = quat_rotate(quat_conj(target.object_quat[t]), obj_acc[t, 3:])
        mujoco.mj_inverse(m, d)
        f = d.qfrc_inverse.copy()
        if carried[t]:
            # the palms supply the object's wrench (force only, split between the contact hands)
            load = f[ov:ov + 3].copy()  # the force the hands must apply to the object (world, N)
            hands = [k for k in range(2) if target.hand_expected[t, k]]
            for k in hands:
                jac = _point_jacobian(m, d, int(m.site_bodyid[palms[k]]), d.site_xpos[palms[k]])[:3]
                # the object pushes back on each palm with -load/k: the joints must add J^T load/k
                f += jac.T @ (load / len(hands))
            f[ov:ov + 6] = 0.0
        on = [k for k in range(2) if stance[t, k]]
        jac = np.vstack([_point_jacobian(m, d, feet[k], d.xpos[feet[k]] + d.xmat[feet[k]].reshape(3, 3) @ SOLE)
                         for k in on])
        a = jac[:, :6].T
        w = a.T @ np.linalg.solve(a @ a.T + cfg.regularization * np.eye(6), f[:6])
        residual[t] = float(np.linalg.norm(f[:6] - a @ w))
        torque[t] = (f - jac.T @ w)[ix.act_qvel]
    limit = em.model.actuator_forcerange
    tau = np.clip(torque, limit[:, 0], limit[:, 1])
    u = target.joint_pos + (tau + ix.kd * target.joint_vel) / ix.kp
    u = np.clip(u, ix.ctrl_range[:, 0], ix.ctrl_range[:, 1])
    return Feedforward(u, torque, stance, carried, residual)

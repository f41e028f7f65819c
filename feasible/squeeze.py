"""Squeeze in the plan's targets: where a hand is expected on the object, its palm target goes inside it.

A kinematic reference puts the palms on the object's surface; position-controlled
arms then press with no force and the object slides out. A target 2 cm inside
the surface holds a box at rest (the hold trial of ``grasp``); lifting and
carrying it needs more: with the body held to its reference, a 2 kg box lifted
at 0.5 m/s slid 12-38 cm down between palms 2 cm in (12-20 N per hand) and
stayed within 5 cm over the 3 s replayed with 5 cm (40-100 N), the default ``depth``
(docs/stages.md, ``feasible``). Per frame with a hand expected in
contact, the arm's PD targets get the offset that, linearised, moves the palm
centre ``depth`` m along the inward surface normal at the surface point nearest
it (`models.geometry` SDF of the object at its reference pose), and the actuated
fingers of that hand (not the thumb yaw) close by ``finger_close`` rad. Offsets
ramp in and out over ``ramp_s`` so contact onsets are not steps.

Offset of one arm (joint space, rad): ``dq = s J^T u / kp`` with ``J`` the palm
site's positional Jacobian on the arm's 7 joints, ``u`` the squeeze direction,
``kp`` the joints' stiffness, and ``s = depth / (u^T J dq_1)`` (the same
construction as the physical hold trial of ``grasp.hold``).

Squeeze direction ``u`` (world frame): ``normal`` — the inward surface normal
at the point nearest the palm centre; ``opposing`` — where both hands are
expected, along the line from this palm centre to the other's (so the two
pushes cancel on the object whatever faces the palms lie on: palms on two
adjacent faces of a box turned to the torso have inward normals whose sum
pushes the box towards the chest), and the inward normal where only one hand
is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from feasible.rollouts import PlanningModel
from feasible.target import PlanTarget
from models import objects
from models.geometry.sdf import object_sdf
from models.robot import names
from spatial.transforms import quat_conj, quat_rotate

__all__ = ["SqueezeConfig", "contact_ramp", "squeeze_offsets"]

F64 = NDArray[np.float64]
_ARM = {s: tuple(j for j in names.ARM_JOINTS if j.startswith(s)) for s in names.SIDES}


@dataclass(frozen=True)
class SqueezeConfig:
    """depth: palm target inside the surface (m); finger_close: extra closure of the actuated fingers
    (rad); ramp_s: ramp in/out time (s); direction: ``normal`` or ``opposing`` (module docstring)."""

    depth: float = 0.05
    finger_close: float = 0.3
    ramp_s: float = 0.2
    direction: Literal["normal", "opposing"] = "normal"

    def __post_init__(self) -> None:
        if self.direction not in ("normal", "opposing"):
            raise ValueError(f"squeeze direction must be 'normal' or 'opposing', not {self.direction!r}")


def contact_ramp(on: NDArray[np.bool_], frames: int) -> F64:
    """1 on contact frames, falling linearly to 0 within ``frames`` of them."""
    idx = np.flatnonzero(on)
    if idx.size == 0:
        return np.zeros(len(on))
    if frames <= 0:
        return on.astype(np.float64)
    dist = np.min(np.abs(np.arange(len(on))[:, None] - idx[None]), axis=1)
    return np.clip(1.0 - dist / (frames + 1), 0.0, 1.0)


def squeeze_offsets(pm: PlanningModel, target: PlanTarget, cfg: SqueezeConfig | None = None) -> F64:
    """Offsets ``(T, 41)`` (rad, actuator order) to add to the reference PD targets."""
    cfg = cfg or SqueezeConfig()
    m, ix = pm.model, pm.index
    d = mujoco.MjData(m)
    sdf = object_sdf(objects.get(target.object_name))
    act = {a: i for i, a in enumerate(names.ACTUATORS)}
    out = np.zeros((target.frames, len(names.ACTUATORS)))
    jac = np.zeros((3, m.nv))
    frames = int(round(cfg.ramp_s * target.fps))
    expected = np.asarray(target.hand_expected, bool)
    weight = np.stack([contact_ramp(expected[:, k], frames) for k in range(len(names.SIDES))], axis=1)
    arms = [np.array([act[j] for j in _ARM[side]]) for side in names.SIDES]
    fingers = [[act[names.hand_name(side, j)] for j in names.HAND_LOCAL_ACTUATED
                if not j.startswith("thumb_proximal_yaw")] for side in names.SIDES]
    sites = [m.site(names.hand_name(side, names.HAND_LOCAL_PALM_SITE)).id for side in names.SIDES]
    for t in np.flatnonzero((weight > 0).any(axis=1)):
        d.qpos[: names.NQ_ROBOT] = target.qpos[t]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        palms = d.site_xpos[sites].copy()
        both = cfg.direction == "opposing" and bool(expected[t].all())
        for k in np.flatnonzero(weight[t] > 0):
            if both:
                u = palms[1 - k] - palms[k]
            else:
                local = quat_rotate(quat_conj(target.object_quat[t]), palms[k] - target.object_pos[t])
                _, _, normal = sdf.query(local[None])
                u = -quat_rotate(target.object_quat[t], np.asarray(normal[0], dtype=np.float64))
            u = u / max(float(np.linalg.norm(u)), 1e-9)
            dofs = ix.act_qvel[arms[k]]
            mujoco.mj_jacSite(m, d, jac, None, sites[k])
            jp = jac[:, dofs]
            dq1 = jp.T @ u / ix.kp[arms[k]]
            out[t, arms[k]] += weight[t, k] * cfg.depth / max(float(u @ jp @ dq1), 1e-9) * dq1
            out[t, fingers[k]] += weight[t, k] * cfg.finger_close
    return out

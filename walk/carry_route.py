"""Where a captured carry is and the footsteps that re-make it (`walk.carry`, steps 1 and 2 of its method).

Interaction frames (frame 0 = seam); world z up, metres, seconds, radians, quaternions wxyz.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from spatial.transforms import quat_yaw, wrap_angle

from .lipm import LipmConfig
from .measure import com_and_soles
from .seam import stance_frame

__all__ = ["CarryConfig", "CarrySpan", "carry_footsteps", "carry_route", "find_carry"]


@dataclass(frozen=True)
class CarryConfig:
    """Detection thresholds (m, m/s, rad), the step budget, and the walk (``walk.lipm.LipmConfig``)."""

    held_m: float = 0.05
    step_speed_m_s: float = 0.3  # as the seam's contact speed
    step_height_m: float = 0.03
    min_shift_m: float = 0.15
    min_turn_rad: float = 0.3
    step_forward_m: float = 0.15  # the walk-up's step_m
    step_lateral_m: float = 0.05
    step_turn_rad: float = 0.25
    morph_steps: int = 2  # steps over which the feet go from the planted stance to the walk's spacing and back
    #: ``held``: walk this far below the mean of the two planted CoM heights (knees bent), within the range
    com_below_m: float = 0.06
    com_height_range_m: tuple[float, float] = (0.52, 0.66)
    #: ``upright``: the CoM height of robot and object while walking (m above the soles); 0.64 bends the
    #: knees about as the walk-ups' 0.6 without an object does (1.2 rad; 0.6 with the box at the chest: 1.55)
    upright_com_height_m: float = 0.64
    posture_weight: float = 10.0  # upper body held to its carry pose (the walk-up's arms swing at 1)
    blend_frames: int = 24  # 0.8 s at 30 fps: the seams lie in a lift and a put-down, and braking them faster
    blend_vel_frames: int = 16  # tips the cart-table ZMP 0.25 m off the CoM (0.13 m with these)
    knee_rad: float = 0.9  # the knees' soft target (rad) during the walk, weight ``knee_weight``
    knee_weight: float = 1.0
    min_start_knee_rad: float = 0.6  # the IK starts from the start frame with the knees bent at least this
    settle_iterations: int = 40  # IK iterations without velocity limits onto the first walk targets
    #: the upper body while walking: ``upright`` (waist straight, the object carried in front of the chest,
    #: the hands holding it by the grasp of the start frame) or ``held`` (the start frame's upper body and
    #: object pose relative to the torso, e.g. bent over as a lift ends)
    posture: Literal["upright", "held"] = "upright"
    chest_gap_m: float = 0.04  # ``upright``: the object's nearest point this far in front of the chest
    chest_front_m: float = 0.10  # the chest's front in the torso link frame (its collision capsule)
    carry_height_m: float = 0.12  # ``upright``: the object frame this high above the torso link frame
    hand_weight: float = 1e3  # ``upright``: the hands' pose tasks (the arms' posture weighs 1)
    max_hand_err_m: float = 0.03  # ``upright`` falls back to ``held`` where the IK's hands miss the grasp more
    #: ``upright``: the pelvis orientation task (placo's default, 1, lets the CoM task tip the pelvis
    #: 40 deg forward rather than bend the knees)
    trunk_weight: float = 100.0
    walk: LipmConfig = LipmConfig()


@dataclass(frozen=True)
class CarrySpan:
    """Interaction frames ``start`` and ``end`` (both feet planted at each) bounding the captured carry."""

    start: int
    end: int


def _stepping(qpos: np.ndarray, fps: float, cfg: CarryConfig) -> np.ndarray:
    """``(T - 1,)`` whether a sole steps over each frame interval (module docstring)."""
    _, soles, _ = com_and_soles(qpos)
    speed = np.linalg.norm(np.diff(soles[..., :2], axis=0), axis=-1) * fps
    high = soles[..., 2] > soles[..., 2].min() + cfg.step_height_m
    return np.any((speed > cfg.step_speed_m_s) | high[:-1] | high[1:], axis=1)


def find_carry(qpos: np.ndarray, object_pose: np.ndarray, fps: float,
               cfg: CarryConfig = CarryConfig()) -> CarrySpan | None:
    """The captured carry of an interaction ``qpos (T, 36)``, ``object_pose (T, 7)`` at ``fps``, or ``None``
    where the object is never carried while the feet step, no planted frame bounds the steps, or the
    stretch barely moves (module docstring)."""
    q = np.asarray(qpos, dtype=np.float64)
    p = np.asarray(object_pose, dtype=np.float64)[:, :3]
    if len(q) < 4:
        return None
    held = (np.linalg.norm(p - p[0], axis=1) > cfg.held_m) & (np.linalg.norm(p - p[-1], axis=1) > cfg.held_m)
    step = _stepping(q, fps, cfg)
    carried = np.flatnonzero(step & held[:-1] & held[1:])
    if carried.size == 0:
        return None
    # frame k is planted when the intervals on both sides of it are still
    still = ~step
    planted = np.r_[False, still[:-1] & still[1:], False]
    before = np.flatnonzero(planted[1:carried[0] + 1]) + 1
    after = np.flatnonzero(planted[carried[-1] + 1:len(q) - 1]) + carried[-1] + 1
    if before.size == 0 or after.size == 0:
        return None
    span = CarrySpan(int(before[-1]), int(after[0]))
    ca, ha, _ = stance_frame(q[span.start])
    cb, hb, _ = stance_frame(q[span.end])
    turn = abs(float(wrap_angle(hb - ha)))
    if np.linalg.norm(cb - ca) < cfg.min_shift_m and turn < cfg.min_turn_rad:
        return None
    return span


def carry_route(q: np.ndarray, span: CarrySpan, cfg: CarryConfig) -> tuple[np.ndarray, np.ndarray]:
    """Stance centres ``(n + 1, 2)`` and headings ``(n + 1,)`` from the start stance to the end stance along
    the captured pelvis path (module docstring, step 2)."""
    seg = q[span.start:span.end + 1]
    ca, ha, _ = stance_frame(q[span.start])
    cb, hb, _ = stance_frame(q[span.end])
    s = np.linspace(0.0, 1.0, len(seg))[:, None]
    centres = seg[:, :2] + (1 - s) * (ca - seg[0, :2]) + s * (cb - seg[-1, :2])
    yaw = np.unwrap(quat_yaw(seg[:, 3:7]))
    yaw = yaw + (1 - s[:, 0]) * wrap_angle(ha - yaw[0]) + s[:, 0] * wrap_angle(hb - yaw[-1])
    # per captured frame interval, the effort in steps: the stance-frame displacement and turn on the ellipsoid
    d = np.diff(centres, axis=0)
    c, sn = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    fwd, lat = d[:, 0] * c + d[:, 1] * sn, -d[:, 0] * sn + d[:, 1] * c
    effort = np.sqrt((fwd / cfg.step_forward_m) ** 2 + (lat / cfg.step_lateral_m) ** 2
                     + (np.diff(yaw) / cfg.step_turn_rad) ** 2)
    e = np.r_[0.0, np.cumsum(effort)]
    n = max(2, int(np.ceil(e[-1])))
    at = np.linspace(0.0, e[-1], n + 1)
    return np.c_[np.interp(at, e, centres[:, 0]), np.interp(at, e, centres[:, 1])], np.interp(at, e, yaw)


def carry_footsteps(q: np.ndarray, span: CarrySpan, cfg: CarryConfig) -> np.ndarray:
    """``(F, 4)`` footsteps x, y, yaw, side: the start feet, the steps along the route, the end feet."""
    centres, yaw = carry_route(q, span, cfg)
    _, ha, feet_a = stance_frame(q[span.start])
    _, hb, feet_b = stance_frame(q[span.end])

    def local(feet: np.ndarray, centre: np.ndarray, heading: float) -> np.ndarray:
        c, s = np.cos(heading), np.sin(heading)
        d = feet[:, :2] - centre
        return np.c_[d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c,
                     wrap_angle(feet[:, 2] - heading)]

    la, lb = local(feet_a, centres[0], ha), local(feet_b, centres[-1], hb)
    half = cfg.walk.feet_spacing_m / 2
    nominal = np.array([[0.0, half, 0.0], [0.0, -half, 0.0]])
    # the foot on the side the body first moves to steps first (its step opens the stance, not closes it);
    # placo moves the foot of footstep 0 first
    first_lat = (centres[1] - centres[0]) @ np.array([-np.sin(ha), np.cos(ha)])
    swing = 0 if first_lat >= 0 else 1
    rows = [[*feet_a[swing], swing], [*feet_a[1 - swing], 1 - swing]]
    side = swing
    n = len(centres) - 1
    for i in range(1, n):
        # each foot's offset in the stance frame: the planted stance's near the ends, the walk's spacing between
        ws = max(0.0, 1.0 - i / cfg.morph_steps)
        we = max(0.0, 1.0 - (n - i) / cfg.morph_steps)
        if ws + we > 1.0:
            ws, we = ws / (ws + we), we / (ws + we)
        off = ws * la[side] + we * lb[side] + (1.0 - ws - we) * nominal[side]
        c, s = np.cos(yaw[i]), np.sin(yaw[i])
        rows.append([centres[i, 0] + c * off[0] - s * off[1], centres[i, 1] + s * off[0] + c * off[1],
                     yaw[i] + off[2], side])
        side = 1 - side
    rows.append([*feet_b[side], side])
    rows.append([*feet_b[1 - side], 1 - side])
    return np.asarray(rows, dtype=np.float64)

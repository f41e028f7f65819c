"""Walk-up quality metrics and gates (the manifest keys of the ``approach`` stage).

All measured on the MJCF (``measure``) from the stored trajectory, at its fps:

* ``terminal_joint_err_deg`` / ``terminal_root_err_cm`` / ``terminal_heading_err_deg``:
  the prefix's last frame advanced by the seam's velocity for one frame vs the seam frame;
* ``seam_qd_jump_rad_s`` / ``seam_root_v_jump_m_s``: |backward − forward| difference at the seam
  (max over joints; root linear speed);
* ``stance_slip_mean_cm_s``: mean horizontal sole speed (forward differences) over the frame
  intervals where a foot is in planned stance at both ends (the seam frame counts as double support);
* ``zmp_inside_frac``: prefix frames whose cart-table ZMP ``c_xy − c_z/g c̈_xy`` (MJCF CoM) is inside
  the convex hull of the supporting soles (``foot_length × foot_width`` rectangles, tolerance
  ``zmp_tol_m``); a sole supports when in planned stance or within ``floor_tol_m`` of the floor
  (the seam frame's lowest sole);
* ``joint_limit_violations``: prefix frames × joints outside the MJCF range;
* ``peak_qd_rad_s``: max joint speed over the prefix and across the seam;
* ``object_clearance_min_m``: least signed distance from the tracked links' frames
  (``names.TRACKED_LINKS``) to the object while the pelvis is more than ``near_m`` from the
  target stance centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from models import objects
from models.geometry.sdf import object_sdf
from models.kinematics import RobotKinematics, full_qpos
from spatial.transforms import quat_conj, quat_mul, quat_rotate, quat_yaw, wrap_angle

from .footsteps import foot_corners
from .measure import com_and_soles
from .placo_robot import mjcf_joint_limits

__all__ = ["GateConfig", "GATE_KEYS", "measure_prefix", "failed_gates", "cart_table_zmp", "zmp_inside_support"]

GATE_KEYS = ("terminal_joint_err_deg", "terminal_root_err_cm", "terminal_heading_err_deg", "seam_qd_jump_rad_s",
             "seam_root_v_jump_m_s", "stance_slip_mean_cm_s", "zmp_inside_frac", "joint_limit_violations",
             "peak_qd_rad_s", "object_clearance_min_m")


@dataclass(frozen=True)
class GateConfig:
    terminal_joint_err_deg: float = 1.0
    terminal_root_err_cm: float = 1.0
    terminal_heading_err_deg: float = 1.0
    seam_qd_jump_rad_s: float = 1.0
    seam_root_v_jump_m_s: float = 0.15
    stance_slip_mean_cm_s: float = 0.5
    zmp_inside_frac: float = 1.0
    peak_qd_rad_s: float = 15.0
    object_clearance_min_m: float = 0.1
    near_m: float = 0.6
    foot_length_m: float = 0.19
    foot_width_m: float = 0.07
    zmp_tol_m: float = 0.005
    floor_tol_m: float = 0.003


def _inside_hull(pts: np.ndarray, p: np.ndarray, tol: float) -> bool:
    hull = ConvexHull(pts)
    return bool(np.all(hull.equations[:, :2] @ p + hull.equations[:, 2] <= tol))


def cart_table_zmp(com: np.ndarray, soles: np.ndarray, fps: float) -> np.ndarray:
    """Cart-table ZMP ``c_xy - (c_z - z_sole) / g * c̈_xy`` (m, world) of a CoM path ``com (T, 3)`` at ``fps``
    over the lower sole of ``soles (T, 2, 3)``; the acceleration is the central second difference (zero at
    both ends)."""
    dt = 1.0 / fps
    acc = np.zeros_like(com)
    acc[1:-1] = (com[2:] - 2 * com[1:-1] + com[:-2]) / dt**2
    return com[:, :2] - (com[:, 2:3] - soles[:, :, 2].min(axis=1, keepdims=True)) / 9.81 * acc[:, :2]


def zmp_inside_support(zmp: np.ndarray, soles: np.ndarray, yaw: np.ndarray, supporting: np.ndarray,
                       cfg: GateConfig = GateConfig()) -> np.ndarray:
    """Per frame, whether ``zmp (T, 2)`` lies in the convex hull of the supporting soles (``supporting (T, 2)``,
    left/right; both where neither), each a ``foot_length x foot_width`` rectangle at ``soles (T, 2, 3)``
    with heading ``yaw (T, 2)``, within ``zmp_tol_m``."""
    inside = np.zeros(len(zmp), dtype=bool)
    for i in range(len(zmp)):
        feet = [k for k in range(2) if supporting[i, k]] or [0, 1]
        pts = np.vstack([foot_corners(soles[i, k], yaw[i, k], cfg.foot_length_m, cfg.foot_width_m) for k in feet])
        inside[i] = _inside_hull(pts, zmp[i], cfg.zmp_tol_m)
    return inside


def measure_prefix(prefix: np.ndarray, interaction: np.ndarray, stance: np.ndarray, fps: float, object_name: str,
                   object_pose: np.ndarray, target_xy: np.ndarray,
                   cfg: GateConfig = GateConfig()) -> dict[str, float | int | bool]:
    """Metrics of ``prefix (P, 36)`` followed by ``interaction (T, 36)`` (frame 0 = seam);
    ``object_pose (7,)`` is the static object pose during the prefix."""
    dt = 1.0 / fps
    seam, nxt = interaction[0], interaction[1]
    last = prefix[-1]
    pred = last[7:] + (nxt[7:] - seam[7:])
    joint_err = np.degrees(np.abs(pred - seam[7:]).max())
    root_err = 100 * np.linalg.norm(last[:3] + (nxt[:3] - seam[:3]) - seam[:3])
    dyaw = quat_yaw(quat_mul(quat_mul(quat_mul(nxt[3:7], quat_conj(seam[3:7])), last[3:7]), quat_conj(seam[3:7])))
    head_err = np.degrees(abs(float(wrap_angle(dyaw))))
    v_before = (seam - last) / dt
    v_after = (nxt - seam) / dt
    qd_jump = float(np.abs(v_before[7:] - v_after[7:]).max())
    rv_jump = float(np.linalg.norm(v_before[:3] - v_after[:3]))
    full = np.vstack([prefix, interaction[:2]])
    qd = np.abs(np.diff(full[:, 7:], axis=0)) / dt
    com, soles, yaw = com_and_soles(full)
    p = prefix.shape[0]
    sv = np.linalg.norm(np.diff(soles[: p + 1, :, :2], axis=0), axis=-1) / dt  # (P, 2)
    st = np.asarray(stance[:p], dtype=bool)
    st_next = np.vstack([st[1:], np.ones((1, 2), dtype=bool)])  # the seam frame stands on both feet
    st_int = st & st_next  # a foot in stance at both ends of the interval
    slip = float(100 * sv[st_int].mean()) if st_int.any() else 0.0
    zmp = cart_table_zmp(com, soles, fps)
    on_floor = soles[:p, :, 2] < soles[p, :, 2].min() + cfg.floor_tol_m  # touching, planned stance or not
    inside = zmp_inside_support(zmp[:p], soles[:p], yaw[:p], st | on_floor, cfg)
    lim = mjcf_joint_limits()
    lo = np.array([v[0] for v in lim.values()])
    hi = np.array([v[1] for v in lim.values()])
    viol = int(((prefix[:, 7:] < lo - 1e-6) | (prefix[:, 7:] > hi + 1e-6)).sum())
    fk = RobotKinematics(sites=())(full_qpos(prefix))
    far = np.linalg.norm(prefix[:, :2] - target_xy, axis=1) > cfg.near_m
    clearance = float("inf")
    if far.any():
        clearance = _clearance(fk.link_pos[far], object_name, np.asarray(object_pose, dtype=np.float64))
    return {
        "terminal_joint_err_deg": float(joint_err), "terminal_root_err_cm": float(root_err),
        "terminal_heading_err_deg": head_err, "seam_qd_jump_rad_s": qd_jump, "seam_root_v_jump_m_s": rv_jump,
        "stance_slip_mean_cm_s": slip, "zmp_inside_frac": float(inside.mean()),
        "joint_limit_violations": viol, "peak_qd_rad_s": float(qd.max()),
        "object_clearance_min_m": clearance,
    }


def _clearance(link_pos: np.ndarray, object_name: str, pose: np.ndarray) -> float:
    sdf = object_sdf(objects.get(object_name))
    pts = link_pos.reshape(-1, 3) - pose[:3]
    local = quat_rotate(quat_conj(pose[3:7])[None], pts)
    return float(sdf.sdf(local).min())


def failed_gates(m: dict, cfg: GateConfig = GateConfig()) -> list[str]:
    """Names of the gates ``m`` fails."""
    bad = []
    for k in ("terminal_joint_err_deg", "terminal_root_err_cm", "terminal_heading_err_deg", "seam_qd_jump_rad_s",
              "seam_root_v_jump_m_s", "stance_slip_mean_cm_s", "peak_qd_rad_s"):
        if not m[k] <= getattr(cfg, k):
            bad.append(k)
    if m["zmp_inside_frac"] < cfg.zmp_inside_frac:
        bad.append("zmp_inside_frac")
    if m["joint_limit_violations"] > 0:
        bad.append("joint_limit_violations")
    if not m["object_clearance_min_m"] >= cfg.object_clearance_min_m:
        bad.append("object_clearance_min_m")
    return bad

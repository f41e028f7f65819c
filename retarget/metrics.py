"""Retargeting quality metrics (the stage's manifest metrics), as pure array functions.

Definitions:

- ``foot_slide_frac``: over the frames in which at least one foot is in stance
  in this and the previous frame, the fraction in which such a foot's sole
  moves more than ``threshold`` (1 cm) horizontally since the previous frame.
- ``penetration_frac`` / ``penetration_max_m``: fraction of frames in which
  some robot collision geom is more than ``threshold`` (2 cm) inside the
  object or the floor; the deepest penetration (m, >= 0).
- ``joint_limit_violations``: number of (frame, joint) values outside the joint
  range by more than ``tol``.
- ``joint_vel_max_rad_s``: largest finite-difference joint speed.
- ``contact_preservation``: over the (frame, hand) pairs in which the human
  hand is in contact, the fraction in which the robot hand's collision
  geometry is within ``threshold`` (3 cm) of the object surface.
- ``keypoint_err_mean_m``: mean of the finite position residuals given.
- ``stance_grounded_frac``: over the (frame, foot) pairs of ``mask`` (held
  stance feet while a hand is on the object), the fraction in which the sole
  is at most ``tol`` (5 mm) above the floor (``z <= tol``; a sole pressed into
  the floor counts as on it, ``penetration_frac`` judges that).

Units: metres, radians, seconds.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "foot_slide_frac",
    "penetration_stats",
    "joint_limit_violations",
    "joint_vel_max",
    "contact_preservation",
    "keypoint_err_mean",
    "stance_grounded_frac",
]

F = NDArray[np.floating]


def foot_slide_frac(sole_xy: F, stance: NDArray[np.bool_], threshold: float = 0.01) -> float:
    """``sole_xy`` (T, n_feet, 2) m, ``stance`` (T, n_feet) -> fraction (0 when there are no stance frames)."""
    step = np.linalg.norm(np.diff(np.asarray(sole_xy, dtype=np.float64), axis=0), axis=-1)  # (T-1, n)
    st = np.asarray(stance, dtype=bool)
    held = st[1:] & st[:-1]
    frames = held.any(axis=1)
    if not frames.any():
        return 0.0
    slid = (held & (step > threshold)).any(axis=1)
    return float(slid[frames].mean())


def penetration_stats(depth: F, threshold: float = 0.02) -> tuple[float, float]:
    """``depth`` (T,) deepest penetration per frame (m, positive inside) -> (frac > threshold, max)."""
    d = np.maximum(np.asarray(depth, dtype=np.float64), 0.0)
    return float((d > threshold).mean()) if d.size else 0.0, float(d.max(initial=0.0))


def joint_limit_violations(q: F, lower: F, upper: F, tol: float = 1e-6) -> int:
    """Count of entries of ``q`` (T, n) outside ``[lower - tol, upper + tol]``."""
    q = np.asarray(q)
    return int(((q < np.asarray(lower) - tol) | (q > np.asarray(upper) + tol)).sum())


def joint_vel_max(q: F, fps: float) -> float:
    """Largest |dq/dt| (rad/s) of ``q`` (T, n) sampled at ``fps``."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[0] < 2:
        return 0.0
    return float(np.abs(np.diff(q, axis=0)).max() * fps)


def contact_preservation(human_contact: NDArray[np.bool_], hand_dist: F, threshold: float = 0.03) -> float:
    """``human_contact`` (T, 2), ``hand_dist`` (T, 2) m -> fraction (1 when the human never touches)."""
    hc = np.asarray(human_contact, dtype=bool)
    if not hc.any():
        return 1.0
    return float((np.asarray(hand_dist)[hc] <= threshold).mean())


def keypoint_err_mean(errors: F) -> float:
    """Mean of the finite entries of ``errors`` (NaN marks terms that were off)."""
    e = np.asarray(errors, dtype=np.float64)
    e = e[np.isfinite(e)]
    return float(e.mean()) if e.size else 0.0


def stance_grounded_frac(sole_z: F, mask: NDArray[np.bool_], tol: float = 0.005) -> float:
    """``sole_z`` (T, 2) m above the floor, ``mask`` (T, 2) -> fraction (1 when ``mask`` is empty)."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return 1.0
    return float((np.asarray(sole_z)[m] <= tol).mean())

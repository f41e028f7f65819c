"""Footstep placement along a planned path (world xy, metres; yaw in rad).

Stance centres are spaced evenly along the path (at most ``step_m`` apart);
footstep ``i`` sits ``feet_spacing/2`` to its side of the centre at arc
length ``s_i`` with the path's heading. Over the last ``morph_m`` of the path
the lateral/forward offsets and yaws morph linearly into those of the target
feet (seen from the target stance frame), so the final steps are ordinary
steps. The first two footsteps are the start stance, the last two are exactly
the target feet. Returned rows:
``x, y, yaw, side`` (side 0 left, 1 right), alternating sides.
"""

from __future__ import annotations

import numpy as np

from spatial.transforms import wrap_angle

from .path import Path2D

__all__ = ["place_footsteps", "foot_corners"]


def place_footsteps(path: Path2D, target_feet: np.ndarray, feet_spacing: float, step_m: float,
                    first_swing: int = 0, morph_m: float = 0.8) -> np.ndarray:
    """Footsteps ``(F, 4)``; ``target_feet (2, 3)`` = (x, y, yaw) of the left and right target soles.

    ``first_swing``: the side (0 left, 1 right) that steps first.
    """
    n = max(2, int(np.ceil(path.length / step_m)))
    s = np.linspace(0.0, path.length, n + 1)[:-1]  # stance centres before the target
    p, yaw = path.at(s)
    sides = [1 - first_swing, first_swing]  # support foot first (placo convention), then the swing foot
    rows = []
    for side in sides:  # start stance, both feet at s = 0
        rows.append((p[0], yaw[0], side))
    side = 1 - first_swing
    for i in range(1, n):
        rows.append((p[i], yaw[i], side))
        side = 1 - side
    # target feet in the target stance frame (origin: their midpoint, x along the final heading)
    h = path.yaw[-1]
    centre = path.points[-1]
    rot = np.array([[np.cos(h), np.sin(h)], [-np.sin(h), np.cos(h)]])
    local = (target_feet[:, :2] - centre) @ rot.T  # (2, 2): forward, left
    dyaw = wrap_angle(target_feet[:, 2] - h)
    s_rows = np.r_[0.0, 0.0, s[1:n]]
    out = []
    for (c, y, sd), si in zip(rows, s_rows):
        b = float(np.clip(1.0 - (path.length - si) / morph_m, 0.0, 1.0))
        side_sign = 1 if sd == 0 else -1
        lat_d = (1 - b) * side_sign * feet_spacing / 2 + b * local[sd, 1]
        fwd_d = b * local[sd, 0]
        yaw = y + b * dyaw[sd]
        off = fwd_d * np.array([np.cos(y), np.sin(y)]) + lat_d * np.array([-np.sin(y), np.cos(y)])
        out.append([c[0] + off[0], c[1] + off[1], yaw, sd])
    # the last two: the target feet, continuing the alternation
    out.append([*target_feet[side], side])
    out.append([*target_feet[1 - side], 1 - side])
    return np.asarray(out, dtype=np.float64)


def foot_corners(pos: np.ndarray, yaw: float, lx: float, ly: float) -> np.ndarray:
    """Corners ``(4, 2)`` (m, floor plane) of an ``lx`` x ``ly`` foot centred at ``pos[:2]``, heading ``yaw``
    (rad): front left, front right, back left, back right (foot frame x forward, y left)."""
    c, s = np.cos(yaw), np.sin(yaw)
    loc = np.array([[lx, ly], [lx, -ly], [-lx, ly], [-lx, -ly]]) / 2
    return pos[:2] + loc @ np.array([[c, s], [-s, c]])

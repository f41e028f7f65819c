"""Top-down plot of walk-up paths and footsteps (world xy, metres).

``plot_approaches(items, object_name, object_pose, path)`` draws, per item,
the planned path, the footsteps (left and right soles as oriented
rectangles) and the start, plus the object's footprint and the target stance.
An item is a mapping with ``path (N, 2)``, ``footsteps (F, 4)`` and a label.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from models import objects
from spatial.transforms import quat_rotate
from walk.footsteps import foot_corners

__all__ = ["plot_approaches"]


def _rect(x: float, y: float, yaw: float, lx: float = 0.19, ly: float = 0.07) -> np.ndarray:
    """The foot's outline (4, 2), corners in drawing order."""
    return foot_corners(np.array([x, y]), yaw, lx, ly)[[0, 1, 3, 2]]


def plot_approaches(items: Sequence[Mapping], object_name: str, object_pose: np.ndarray, path, title: str = "") -> None:
    fig = Figure(figsize=(6.5, 6.5))
    ax = fig.subplots()
    obj = objects.get(object_name)
    b = np.asarray(obj.bounds).reshape(2, 3)
    corners = np.array([[b[i, 0], b[j, 1], 0.0] for i, j in ((0, 0), (1, 0), (1, 1), (0, 1))])
    foot = quat_rotate(np.asarray(object_pose[3:7])[None], corners)[:, :2] + object_pose[:2]
    ax.add_patch(Polygon(foot, closed=True, color="0.5", alpha=0.6, label=f"object ({object_name})"))
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, it in enumerate(items):
        c = colors[k % len(colors)]
        p = np.asarray(it["path"])
        ax.plot(p[:, 0], p[:, 1], color=c, lw=1.5, label=it.get("label", f"start {k}"))
        ax.plot(p[0, 0], p[0, 1], "o", color=c)
        for x, y, yaw, side in np.asarray(it["footsteps"]):
            ax.add_patch(Polygon(_rect(x, y, yaw), closed=True, fill=side == 0, ec=c, fc=c, alpha=0.5, lw=0.6))
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "walk-up paths and footsteps (filled: left sole)")
    ax.autoscale_view()
    fig.tight_layout()
    fig.savefig(path, dpi=110)

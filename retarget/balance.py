"""Static balance in double support: the robot's centre of mass over the rectangle its two feet span.

A human's crouch copied joint by joint onto the G1 can leave the robot's centre
of mass (CoM) behind its heels (the G1's legs, trunk and arms weigh differently
from a person's): a pose no physical robot can hold. While both feet are in
stance, the IK therefore keeps the horizontal CoM inside the support rectangle
of the two soles, shrunk by a margin: in the frame of the feet's mean heading
(x forward, y left), ``x`` between the rearmost heel and the foremost toe and
``y`` between the two outer edges. Each bound is one linear row in the QP step
(`models.qp`, the same soft-row form as the collision rows: a bound violated at
the start of a step gets a penalised slack, so the QP stays feasible)::

    a^T (c + J_c dq) <= h   ->   (a^T J_c) dq <= gain * (h - a^T c)

with ``c`` the robot's CoM (its pelvis subtree), ``J_c`` its Jacobian and ``a``
a unit horizontal direction. Foot dimensions are the simulation's contact
points, in each ankle-roll link's frame (metres), from the retargeting table's
``balance`` section. World frame z up, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = ["SupportConfig", "SupportRows", "support_rectangle"]

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class SupportConfig:
    """The sole's extent in its ankle frame (m): ``heel_x`` and ``toe_x`` along the foot, ``half_width``
    across it; ``margin`` (m) keeps the CoM that far inside; ``gain`` as the collision rows' gain."""

    heel_x: float
    toe_x: float
    half_width: float
    margin: float
    gain: float = 0.5


def support_rectangle(ankle_pos: F64, ankle_yaw: F64, cfg: SupportConfig) -> tuple[F64, F64, F64]:
    """The double-support rectangle of two feet: its axes ``(2, 2)`` (rows: forward, left; world xy),
    lower and upper bounds ``(2,)`` of the CoM's coordinates along them (metres, margin applied).

    ``ankle_pos (2, 3)`` and ``ankle_yaw (2,)`` (rad) are the ankle-roll links' world positions and
    headings. The axes follow the mean heading of the two feet."""
    yaw = float(np.arctan2(np.sin(ankle_yaw).sum(), np.cos(ankle_yaw).sum()))
    axes = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
    pts = []
    for p, y in zip(np.asarray(ankle_pos)[:, :2], ankle_yaw):
        fwd, left = np.array([np.cos(y), np.sin(y)]), np.array([-np.sin(y), np.cos(y)])
        for x in (cfg.heel_x, cfg.toe_x):
            for s in (-cfg.half_width, cfg.half_width):
                pts.append(p + x * fwd + s * left)
    coords = np.asarray(pts) @ axes.T  # (8, 2) corners along the rectangle's axes
    lo = coords.min(axis=0) + cfg.margin
    hi = coords.max(axis=0) - cfg.margin
    mid = 0.5 * (lo + hi)
    return axes, np.minimum(lo, mid), np.maximum(hi, mid)


class SupportRows:
    """The four balance rows of one IK model (module docstring)."""

    def __init__(self, model: mujoco.MjModel, root_body: int, foot_bodies: tuple[int, int], cfg: SupportConfig):
        self.model = model
        self.root = int(root_body)
        self.feet = [int(b) for b in foot_bodies]
        self.cfg = cfg
        self._jac = np.zeros((3, model.nv))

    def com(self, data: mujoco.MjData) -> F64:
        """The robot's CoM (world, m) at the current kinematics (``mj_comPos`` done)."""
        return data.subtree_com[self.root].copy()

    def bounds(self, data: mujoco.MjData) -> tuple[F64, F64, F64]:
        """``support_rectangle`` of the feet at the current kinematics."""
        pos = data.xpos[self.feet]
        yaw = np.array([np.arctan2(data.xmat[b].reshape(3, 3)[1, 0], data.xmat[b].reshape(3, 3)[0, 0])
                        for b in self.feet])
        return support_rectangle(pos, yaw, self.cfg)

    def rows(self, data: mujoco.MjData, active_dofs: NDArray[np.int64]) -> tuple[F64, F64]:
        """``(A (4, n_active), b (4,))``: ``A dq <= b`` keeps the CoM inside (module docstring)."""
        axes, lo, hi = self.bounds(data)
        c = self.com(data)[:2]
        mujoco.mj_jacSubtreeCom(self.model, data, self._jac, self.root)
        jc = self._jac[:2][:, active_dofs]  # (2, n)
        a = axes @ jc  # (2, n): the CoM's rate along each axis
        proj = axes @ c
        A = np.vstack([a, -a])
        b = self.cfg.gain * np.concatenate([hi - proj, proj - lo])
        return A, b

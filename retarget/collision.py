"""Soft non-penetration of every robot collision geom against the floor, the object and itself.

For each pair closer than its detection distance the IK gets one linearised
constraint; rows already violated at ``dq = 0`` get a slack ``s >= 0``
(:mod:`retarget.qp`)::

    -n^T (J_p(x1) - J_p(x2)) dq - s <= gain * (d - d_min)

where ``d`` is MuJoCo's signed distance of the pair (``mj_geomDistance``,
negative when penetrating), ``x1`` the witness point on the robot geom and
``x2`` the one on the other geom (``J_p(x2) = 0`` for the floor and the
object, which the IK does not move), ``n`` the unit direction in which moving
``x1`` increases ``d`` and ``J_p`` world translational Jacobians. The slack is
penalised in the cost, so a pair that cannot be separated (the object moved
into the robot, a target pulls a limb through it) costs a lot but never makes
the QP infeasible.

Pairs and their minimum distance ``d_min`` (``CollisionMargins``):

- every robot geom vs the floor (``body_floor``, ``hand_floor``);
- every robot geom vs every object collision geom (``body_object``; hands
  ``hand_object``, which may be negative: palm contact);
- robot vs robot (``self_min``): the pairs MuJoCo itself would collide in the
  simulation (contype/conaffinity, no parent-child, no excluded body pairs),
  except finger-vs-finger pairs of one hand (the hand stage owns the fingers)
  and pairs two joints apart in the tree (knee brace vs foot: always within a
  few cm, kept apart by the joint ranges).

:meth:`SoftCollision.distances` evaluates every pair exactly for the metrics.
Distances in metres, world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from retarget.model import IKModel

__all__ = ["CollisionRows", "PairDistances", "SoftCollision", "FLOOR", "OBJECT", "SELF"]

F64 = NDArray[np.float64]
FLOOR, OBJECT, SELF = 0, 1, 2


@dataclass
class CollisionRows:
    """Constraint rows ``A dq_active - s <= b`` for the pairs within their detection distance."""

    A: F64  # (k, n_active)
    b: F64  # (k,)
    dist: F64  # (k,) signed distances (m)
    pair: NDArray[np.int64]  # (k,) pair indices


@dataclass
class PairDistances:
    """Per-frame exact distances for metrics (m, negative inside)."""

    floor: F64  # (n_robot_geoms,) distance of each robot geom to the floor
    object: F64  # (n_robot_geoms,) min distance of each robot geom to the object geoms
    hand: F64  # (2,) min distance of each hand's geoms (left, right) to the object
    self_min: float  # smallest robot-robot distance over the self pairs


def _self_pairs(ikm: IKModel) -> list[tuple[int, int]]:
    """Robot geom pairs the simulation collides (module docstring)."""
    m = ikm.model
    excluded = {int(x) for x in m.exclude_signature}
    filter_parent = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
    hand_of = {}
    for side, gs in ikm.hand_geoms.items():
        for g in gs.tolist():
            hand_of[g] = side
    geoms = ikm.robot_geoms.tolist()
    out = []
    for i, a in enumerate(geoms):
        for b in geoms[i + 1:]:
            ba, bb = int(m.geom_bodyid[a]), int(m.geom_bodyid[b])
            if ba == bb:
                continue
            if not ((m.geom_contype[a] & m.geom_conaffinity[b]) or (m.geom_contype[b] & m.geom_conaffinity[a])):
                continue
            if ((min(ba, bb) << 16) + max(ba, bb)) in excluded:
                continue
            if filter_parent and (m.body_parentid[ba] == bb or m.body_parentid[bb] == ba):
                continue
            pa, pb = int(m.body_parentid[ba]), int(m.body_parentid[bb])
            if m.body_parentid[pa] == bb or m.body_parentid[pb] == ba:  # grandparent and grandchild
                continue
            if a in hand_of and hand_of.get(b) == hand_of[a]:
                continue
            out.append((a, b))
    return out


class SoftCollision:
    """Pairs, broad phase and constraint rows (built once per IK model)."""

    def __init__(self, ikm: IKModel):
        m = ikm.model
        c = ikm.table.collision
        self.model = m
        self.ikm = ikm
        self.gain = c.gain
        hand = set(np.concatenate(list(ikm.hand_geoms.values())).tolist())
        g1, g2, kind, dmin, det = [], [], [], [], []
        for g in ikm.robot_geoms.tolist():
            h = g in hand
            g1.append(g), g2.append(ikm.floor_geom), kind.append(FLOOR)
            dmin.append(c.hand_floor if h else c.body_floor), det.append(c.detect_floor)
            for o in ikm.object_geoms.tolist():
                g1.append(g), g2.append(o), kind.append(OBJECT)
                dmin.append(c.hand_object if h else c.body_object), det.append(c.detect_hand if h else c.detect)
        for a, b in _self_pairs(ikm):
            g1.append(a), g2.append(b), kind.append(SELF), dmin.append(c.self_min), det.append(c.detect_self)
        self.g1 = np.array(g1, dtype=np.int64)
        self.g2 = np.array(g2, dtype=np.int64)
        self.kind = np.array(kind, dtype=np.int64)
        self.is_floor = self.kind == FLOOR
        self.dmin = np.array(dmin)
        #: per-pair detection distance (m): body vs object farther out than hand, floor and self
        #: pairs, whose geoms sit near their margins much of the time
        self.detect = np.array(det)
        self.body1 = m.geom_bodyid[self.g1].astype(np.int64)
        self.body2 = m.geom_bodyid[self.g2].astype(np.int64)
        self.rb1 = m.geom_rbound[self.g1].copy()
        self.rb2 = np.where(self.is_floor, 0.0, m.geom_rbound[self.g2])
        self._fromto = np.zeros(6)
        # plain Python lists for the per-pair loop (numpy scalar access costs more than the query)
        self._g1_list = self.g1.tolist()
        self._g2_list = self.g2.tolist()
        self._det_list = self.detect.tolist()
        self._body1_list = self.body1.tolist()
        self._body2_list = self.body2.tolist()
        self._self_list = (self.kind == SELF).tolist()
        # index of each pair's robot geom in ikm.robot_geoms, for per-geom reductions
        order = {g: i for i, g in enumerate(ikm.robot_geoms.tolist())}
        self.geom_index = np.array([order[g] for g in g1], dtype=np.int64)
        self.hand_side = np.full(len(g1), -1, dtype=np.int64)
        for s, side in enumerate(("left", "right")):
            self.hand_side[np.isin(self.g1, ikm.hand_geoms[side]) & (self.kind == OBJECT)] = s

    @property
    def n_pairs(self) -> int:
        return int(self.g1.size)

    def floor_pairs(self, geoms: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Mask over pairs: the floor pairs of ``geoms``."""
        return self.is_floor & np.isin(self.g1, geoms)

    def _candidates(self, data: mujoco.MjData, reach: float | F64) -> NDArray[np.int64]:
        """Pairs whose bounding spheres (or sphere and floor plane) are within ``reach``."""
        p1 = data.geom_xpos[self.g1]
        p2 = data.geom_xpos[self.g2]
        fl = self.is_floor  # the floor plane is z-up through its origin (models.scene)
        gap = np.empty(self.g1.size)
        gap[fl] = (p1[fl, 2] - p2[fl, 2]) - self.rb1[fl]
        nf = ~fl
        gap[nf] = np.linalg.norm(p1[nf] - p2[nf], axis=1) - self.rb1[nf] - self.rb2[nf]
        return np.flatnonzero(gap < reach)

    def rows(self, data: mujoco.MjData, active_dofs: NDArray[np.int64],
             skip: NDArray[np.bool_] | None = None) -> CollisionRows:
        """Constraint rows at the current kinematics (``mj_kinematics`` and ``mj_comPos`` done).

        ``skip``: mask over pairs left out (e.g. ``floor_pairs`` of feet a stance term holds).
        """
        m = self.model
        cand = self._candidates(data, self.detect)
        if skip is not None:
            cand = cand[~skip[cand]]
        g1, g2, det = self._g1_list, self._g2_list, self._det_list
        ft = self._fromto
        hits, dist, fromto = [], [], []
        for i in cand.tolist():
            d = mujoco.mj_geomDistance(m, data, g1[i], g2[i], det[i], ft)
            if d < det[i]:
                hits.append(i)
                dist.append(d)
                fromto.append(ft.copy())
        k = len(hits)
        if k == 0:
            z = np.zeros(0)
            return CollisionRows(np.zeros((0, active_dofs.size)), z, z, np.zeros(0, dtype=np.int64))
        pair = np.array(hits, dtype=np.int64)
        dist_a = np.array(dist)
        ft_a = np.array(fromto)
        n = self._normals(data, pair, dist_a, ft_a)
        J = np.empty((k, 3, m.nv))
        J2 = np.empty((3, m.nv))
        b1, b2, is_self = self._body1_list, self._body2_list, self._self_list
        for r, i in enumerate(hits):
            mujoco.mj_jac(m, data, J[r], None, ft_a[r, :3], b1[i])
            if is_self[i]:
                mujoco.mj_jac(m, data, J2, None, ft_a[r, 3:], b2[i])
                J[r] -= J2
        A = -np.einsum("ki,kij->kj", n, J[:, :, active_dofs])
        return CollisionRows(A, self.gain * (dist_a - self.dmin[pair]), dist_a, pair)

    def _normals(self, data: mujoco.MjData, pair: NDArray[np.int64], dist: F64, ft: F64) -> F64:
        """Unit directions (k, 3) in which moving the first witness points increases the distances."""
        v = ft[:, 3:] - ft[:, :3]
        nv = np.linalg.norm(v, axis=1)
        n = v * (np.where(dist >= 0, -1.0, 1.0) / np.maximum(nv, 1e-12))[:, None]
        for r in np.flatnonzero(nv <= 1e-9).tolist():  # touching exactly: no witness direction
            i = int(pair[r])
            if self.is_floor[i]:
                n[r] = data.geom_xmat[self.g2[i]].reshape(3, 3)[:, 2]
            else:
                d = data.geom_xpos[self.g1[i]] - data.geom_xpos[self.g2[i]]
                n[r] = d / max(float(np.linalg.norm(d)), 1e-12)
        return n

    def distances(self, data: mujoco.MjData, reach: float = 0.5) -> PairDistances:
        """Exact signed distances of every robot geom to the floor and the object, per hand, and the
        smallest self distance. Pairs farther than ``reach`` (by bounding spheres) report ``reach``."""
        ng = self.ikm.robot_geoms.size
        floor = np.full(ng, reach)
        obj = np.full(ng, reach)
        hand = np.full(2, reach)
        self_min = reach
        m, ft = self.model, self._fromto
        g1, g2 = self._g1_list, self._g2_list
        kind = self.kind
        for i in self._candidates(data, reach).tolist():
            d = min(mujoco.mj_geomDistance(m, data, g1[i], g2[i], reach, ft), reach)
            k = kind[i]
            gi = self.geom_index[i]
            if k == FLOOR:
                floor[gi] = min(floor[gi], d)
            elif k == OBJECT:
                obj[gi] = min(obj[gi], d)
                s = self.hand_side[i]
                if s >= 0:
                    hand[s] = min(hand[s], d)
            else:
                self_min = min(self_min, d)
        return PairDistances(floor=floor, object=obj, hand=hand, self_min=float(self_min))

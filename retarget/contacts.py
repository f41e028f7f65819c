"""Object-relative palm targets from the human hand contacts, with opposite-face assignment.

In every frame where a human hand is in contact (a label 1 on any of its
joints), its robot palm site gets a target ON THE OBJECT SURFACE, expressed in
the object frame so that it moves with the object:

- Box-like objects (the largest box primitive): the palm goes on one face,
  chosen once per contact segment at its onset and kept until release. A
  single hand takes the face nearest its human palm. When the other hand is
  (or becomes, within the segment) in contact too, the two hands take OPPOSITE
  faces: the opposite of the other hand's face if that one is already held,
  otherwise the pair of opposite faces nearest the two human palms at the first
  frame both touch. Within a segment the target is the point of the assigned
  face nearest the human palm, kept ``inset`` inside the face edges.
- Other objects: the surface point nearest the human palm (``models.geometry.sdf``).

The target is ``standoff`` outside the surface along the outward normal; the
palm normal should point into the surface (``-normal``). For ``approach``
frames before each contact onset the palm is led in along the normal from
``approach_m`` outside the onset target, so it arrives on the assigned face
from the outside instead of being caught by the non-penetration constraints on
the wrong side of the object. The lead-in starts where the palm IS when it
begins (`lead_in_blend`): its target blends, with a smoothstep over the lead-in
frames, from that palm position to the approach path, so a palm that the
scaled human arm holds far from the object (a robot shorter than the subject
reaching for an object kept at the subject's height) is brought in over the
lead-in instead of being pulled there in one frame (a target switched on at full
weight far from the palm makes the IK drop the pelvis by up to ~20 cm within a
few frames on a synthetic box pick-up).

Frames: object frame = the object model's frame (the mesh frame for OMOMO
objects), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from models.objects import ObjectModel, Primitive
from retarget.stance import runs
from spatial.transforms import quat_conj, quat_rotate

__all__ = ["PalmPlan", "plan_palm_targets", "lead_in_runs", "lead_in_blend", "to_object_frame", "to_world",
           "largest_box"]

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class PalmPlan:
    """Palm targets of both hands (index 0 left, 1 right) in the object frame.

    Attributes:
        active: (T, 2) human hand in contact.
        target: (T, 2) palm target on: contact or approach frames.
        pos: (T, 2, 3) palm-site target (m, object frame); NaN where off.
        normal: (T, 2, 3) outward surface normal at the target (object frame).
        face: (T, 2) box face id ``2 * axis + (sign > 0)``; -1 where off or not a box.
    """

    active: NDArray[np.bool_]
    target: NDArray[np.bool_]
    pos: F64
    normal: F64
    face: NDArray[np.int64]


def to_object_frame(points: F64, pose: F64) -> F64:
    """World points (T, ..., 3) into the object frame of poses (T, 7)."""
    shape = (pose.shape[0],) + (1,) * (points.ndim - 2) + (4,)
    p = pose[:, :3].reshape(shape[:-1] + (3,))
    return quat_rotate(quat_conj(pose[:, 3:]).reshape(shape), points - p)


def to_world(points: F64, pose: F64) -> F64:
    """Object-frame points or directions (T, ..., 3) to the world (``pose`` (T, 7)); directions:
    pass ``pose`` with zero positions."""
    shape = (pose.shape[0],) + (1,) * (points.ndim - 2) + (4,)
    p = pose[:, :3].reshape(shape[:-1] + (3,))
    return quat_rotate(pose[:, 3:].reshape(shape), points) + p


def largest_box(obj: ObjectModel) -> Primitive | None:
    boxes = [p for p in obj.primitives if p.kind == "box"]
    return max(boxes, key=lambda p: float(np.prod(p.size))) if boxes else None


class _Box:
    """Face geometry of a box primitive (primitive frame: centre ``c``, rotation ``R``, half sizes ``h``)."""

    def __init__(self, prim: Primitive, inset: float):
        self.c = np.asarray(prim.pos)
        self.R = np.asarray(prim.rotation)
        self.h = np.asarray(prim.size)
        self.inset = np.minimum(inset, 0.5 * self.h)

    def local(self, p: F64) -> F64:
        return (p - self.c) @ self.R

    def face_point(self, u: F64, face: int) -> F64:
        """Point of ``face`` nearest to box-local points ``u`` (..., 3), kept ``inset`` from the edges."""
        k, sign = divmod(face, 2)
        lim = self.h - self.inset
        out = np.clip(u, -lim, lim)
        out[..., k] = self.h[k] if sign else -self.h[k]
        return out

    def face_distance(self, u: F64, face: int) -> F64:
        return np.linalg.norm(u - self.face_point(u, face), axis=-1)

    def normal_local(self, face: int) -> F64:
        k, sign = divmod(face, 2)
        n = np.zeros(3)
        n[k] = 1.0 if sign else -1.0
        return n

    def to_object(self, u: F64) -> F64:
        return u @ self.R.T + self.c

    def nearest_face(self, u: F64) -> int:
        return int(np.argmin([self.face_distance(u, f) for f in range(6)]))

    def opposite_pair(self, u_a: F64, u_b: F64) -> tuple[int, int]:
        """Faces (for a, for b) on opposite sides of one axis, minimising the summed distances."""
        best = None
        for f in range(6):
            g = f ^ 1
            cost = float(self.face_distance(u_a, f) + self.face_distance(u_b, g))
            if best is None or cost < best[0]:
                best = (cost, f, g)
        assert best is not None
        return best[1], best[2]


def plan_palm_targets(palm_local: F64, active: NDArray[np.bool_], obj: ObjectModel, *,
                      standoff: float = 0.012, inset: float = 0.03, approach: int = 10,
                      approach_m: float = 0.10) -> PalmPlan:
    """Palm targets (module docstring) from the human palm points in the object frame.

    Args:
        palm_local: (T, 2, 3) human palm points (left, right) in the object frame.
        active: (T, 2) human hand contact.
        obj: the object.
        standoff: target distance outside the surface (m).
        inset: minimum distance of a box target from the face edges (m).
        approach: number of lead-in frames before each contact onset (0: none).
        approach_m: lead-in start distance outside the onset target (m).
    """
    T = palm_local.shape[0]
    active = np.asarray(active, dtype=bool)
    pos = np.full((T, 2, 3), np.nan)
    normal = np.full((T, 2, 3), np.nan)
    face = np.full((T, 2), -1, dtype=np.int64)
    prim = largest_box(obj)
    if prim is None:
        from models.geometry.sdf import object_sdf

        sdf = object_sdf(obj)
        for s in range(2):
            idx = np.flatnonzero(active[:, s])
            if idx.size:
                _, closest, n = sdf.query(palm_local[idx, s])
                pos[idx, s] = closest + standoff * n
                normal[idx, s] = n
        return _lead_in(PalmPlan(active, active.copy(), pos, normal, face), approach, approach_m)

    box = _Box(prim, inset)
    u = box.local(palm_local)  # (T, 2, 3)
    segments = sorted((a, s, b) for s in range(2) for a, b in runs(active[:, s]))
    for a, s, b in segments:
        o = 1 - s
        if active[a, o] and face[a, o] >= 0:
            f = int(face[a, o]) ^ 1
        else:
            both = np.flatnonzero(active[a:b, o])
            if both.size:
                t1 = a + int(both[0])
                f, _ = box.opposite_pair(u[t1, s], u[t1, o])
            else:
                f = box.nearest_face(u[a, s])
        face[a:b, s] = f
        pos[a:b, s] = box.to_object(box.face_point(u[a:b, s], f) + standoff * box.normal_local(f))
        normal[a:b, s] = box.R @ box.normal_local(f)
    return _lead_in(PalmPlan(active, active.copy(), pos, normal, face), approach, approach_m)


def lead_in_runs(plan: PalmPlan) -> list[tuple[int, int, int]]:
    """``(hand, start, onset)`` of every lead-in: frames ``[start, onset)`` with a palm target before a
    contact onset at ``onset``."""
    out = []
    for s in range(2):
        lead = plan.target[:, s] & ~plan.active[:, s]
        for a, b in runs(lead):
            if b < len(lead) and plan.active[b, s]:
                out.append((s, a, b))
    return out


def lead_in_blend(t: int, start: int, onset: int, palm0: F64, dir0: F64, target: F64, direction: F64
                  ) -> tuple[F64, F64]:
    """Palm target and palm direction at lead-in frame ``t`` of ``[start, onset)``: a smoothstep blend
    from the palm's position ``palm0`` and normal ``dir0`` when the lead-in began to the planned
    ``target`` and ``direction`` (reached at the onset). Positions in one frame, directions unit."""
    x = (t - start + 1) / (onset - start + 1)
    a = x * x * (3.0 - 2.0 * x)
    p = (1.0 - a) * palm0 + a * target
    d = (1.0 - a) * dir0 + a * direction
    n = float(np.linalg.norm(d))
    return p, (d / n if n > 1e-9 else direction)


def _lead_in(plan: PalmPlan, frames: int, dist: float) -> PalmPlan:
    """Add approach targets before each contact onset (in place; returns ``plan``)."""
    if frames <= 0:
        return plan
    for s in range(2):
        for a, _ in runs(plan.active[:, s]):
            for k in range(1, frames + 1):
                t = a - k
                if t < 0 or plan.target[t, s]:
                    break
                n = plan.normal[a, s]
                plan.pos[t, s] = plan.pos[a, s] + n * dist * k / frames
                plan.normal[t, s] = n
                plan.face[t, s] = plan.face[a, s]
                plan.target[t, s] = True
    return plan
